"""Reading the files a user hands the command line: scenario and project TOML, the JSON
and CSV records smc-mj wrote (``metrics.json``, ``results.csv``, ``margin.json``,
``tune.json``, ``compare.json``, ``sweep.json``, ``units.json``, golden records).

Whatever the bytes (another encoding, truncated, nested past the parser's depth, a
structure smc-mj never wrote), a failure is one :class:`~smc_mj.errors.ConfigError`
line naming the file, what is wrong and the fix. :func:`interpreting` extends that to
the code that reads a record's fields: a missing key or a value of the wrong type in the
file is the file's error, not a traceback.
"""

from __future__ import annotations

import json
import tomllib
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from smc_mj.errors import ConfigError, SmcMjError

#: the errors that reading a record's fields raises on content it did not expect
CONTENT_ERRORS = (KeyError, TypeError, ValueError, AttributeError, IndexError, RecursionError, OverflowError)


def _one_line(text: str, limit: int = 200) -> str:
    text = " ".join(str(text).split())
    return text if len(text) <= limit else text[: limit - 3] + "..."


def read_text(path: Path, *, what: str, fix: str) -> str:
    """``path`` as UTF-8 text; ``what`` names the file's role (``"scenario file"``) and
    ``fix`` says what to do, both in the error."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such {what}; {fix}") from None
    except IsADirectoryError:
        raise ConfigError(f"{path}: is a directory, not a {what}; {fix}") from None
    except OSError as err:
        raise ConfigError(f"{path}: cannot read the {what} ({err.strerror or err}); {fix}") from None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as err:
        raise ConfigError(
            f"{path}: the {what} is not UTF-8 text (byte 0x{data[err.start]:02x} at offset {err.start}); "
            f"save it as UTF-8, or {fix}"
        ) from None


def parse_toml(text: str, *, where: str, what: str, fix: str) -> dict:
    """``text`` parsed as TOML; ``where`` names its source in the error."""
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ConfigError(f"{where}: the {what} is not valid TOML ({_one_line(err)}); {fix}") from None
    except RecursionError:
        raise ConfigError(f"{where}: the {what} nests tables or arrays too deeply to read; {fix}") from None


def read_toml(path: Path, *, what: str, fix: str) -> dict:
    return parse_toml(read_text(path, what=what, fix=fix), where=str(path), what=what, fix=fix)


def read_json(path: Path, *, what: str, fix: str, kind: type | None = dict) -> Any:
    """``path`` parsed as JSON, whose top level must be a ``kind`` (``None``: anything)."""
    text = read_text(path, what=what, fix=fix)
    try:
        data = json.loads(text)
    except json.JSONDecodeError as err:
        raise ConfigError(
            f"{path}: the {what} is not valid JSON ({err.msg} at line {err.lineno} column {err.colno}; "
            f"truncated?); {fix}"
        ) from None
    except (RecursionError, ValueError) as err:
        raise ConfigError(f"{path}: the {what} cannot be read as JSON ({_one_line(err)}); {fix}") from None
    if kind is not None and not isinstance(data, kind):
        raise ConfigError(f"{path}: the {what} holds a JSON {type(data).__name__}, not an object; {fix}")
    return data


def read_csv(path: Path, *, what: str, fix: str) -> list[dict]:
    """The rows of a CSV file with a header line, as dicts."""
    import csv
    import io

    text = read_text(path, what=what, fix=fix)
    try:
        rows = list(csv.DictReader(io.StringIO(text, newline="")))
    except csv.Error as err:
        raise ConfigError(f"{path}: the {what} is not valid CSV ({_one_line(err)}); {fix}") from None
    for i, row in enumerate(rows, start=2):
        if None in row or None in row.values():
            raise ConfigError(f"{path}: line {i} of the {what} has not as many cells as its header; {fix}")
    return rows


def _describe(err: BaseException) -> str:
    if isinstance(err, KeyError):
        return f"lacks the field {_one_line(err.args[0] if err.args else err)!r}"
    if isinstance(err, RecursionError):
        return "nests too deeply"
    return f"holds a value smc-mj cannot read ({type(err).__name__}: {_one_line(err)})"


@contextmanager
def interpreting(path: Path | str, *, what: str, fix: str) -> Iterator[None]:
    """Turn an error of reading a record's fields (:data:`CONTENT_ERRORS`) inside the
    block into one line blaming ``path``; the project's own errors pass unchanged."""
    try:
        yield
    except SmcMjError:
        raise
    except CONTENT_ERRORS as err:
        raise ConfigError(f"{path}: the {what} {_describe(err)}, not as smc-mj writes it; {fix}") from None
