"""What several test modules use and none owns: running a command, the Debian tools some
tests need, the safety report, driver messages, the field faults. On the import path through
``pythonpath`` in pyproject.toml; a test imports ``helpers.<module>``, never another test."""
