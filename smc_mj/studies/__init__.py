"""What runs scenarios: sweeps and their workers, margins, tuning, golden bands, fits, comparisons, the ledger.
May import scenario/, harness/, plants/, control/ and the top-level helpers; never outputs/ or cli/."""
