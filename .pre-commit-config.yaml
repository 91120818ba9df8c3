# The same checks .ci/run makes before the tests: `pre-commit install`, then every commit
# is linted, format-checked and type-checked (the tools as pinned in pyproject's test extra).
repos:
  - repo: local
    hooks:
      - id: ruff
        name: ruff check
        entry: ruff check --fix
        language: system
        types: [python]
      - id: ruff-format
        name: ruff format
        entry: ruff format
        language: system
        types: [python]
      - id: mypy
        name: mypy (the control maths)
        entry: mypy
        language: system
        pass_filenames: false
        types: [python]
