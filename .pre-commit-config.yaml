# The same checks as .ci/run, with the tools pinned in pyproject.toml's [test] extra
# (pip install -e ".[dev]"; pre-commit install). Local hooks: nothing is fetched.
repos:
  - repo: local
    hooks:
      - id: ruff-check
        name: ruff check
        entry: ruff check
        language: system
        types: [python]
      - id: ruff-format
        name: ruff format --check
        entry: ruff format --check
        language: system
        types: [python]
      - id: mypy
        name: mypy (src/hexcpg, config in pyproject.toml)
        entry: mypy
        language: system
        types: [python]
        pass_filenames: false
