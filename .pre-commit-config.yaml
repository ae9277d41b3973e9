# The same checks as CI's `./studio.sh lint` (config in pyproject.toml), run from the
# project venv so versions match constraints.txt: `.venv/bin/pre-commit install` (pre-commit
# is not a dependency; `pip install pre-commit` into the venv first).
repos:
  - repo: local
    hooks:
      - id: ruff
        name: ruff check
        entry: .venv/bin/ruff check --force-exclude
        language: system
        types: [python]
      - id: import-linter
        name: import contracts (lint-imports)
        entry: .venv/bin/lint-imports
        language: system
        pass_filenames: false
        types: [python]
      - id: mypy
        name: mypy nsm_core
        entry: .venv/bin/mypy
        language: system
        pass_filenames: false
        files: ^nsm_core/
        types: [python]
