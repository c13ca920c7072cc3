"""The malformed-input campaign's oracle (docs/safety.md rule 5), as a library.

- :mod:`~agriq_drake.testing.fuzz.wire`: the reference wire format of every subscribed type;
- :mod:`~agriq_drake.testing.fuzz.channels`: the channels, their valid messages and rules;
- :mod:`~agriq_drake.testing.fuzz.logs`: the receivers' rejection log and its rate limit;
- :mod:`~agriq_drake.testing.fuzz.part_a`: decode and validation, payload by payload;
- :mod:`~agriq_drake.testing.fuzz.part_b`: malformed datagrams in the running loop;
- :mod:`~agriq_drake.testing.fuzz.campaign`: both parts (:func:`~agriq_drake.testing.fuzz.campaign.run`).

``benchmarks/safety_fuzz.py`` is the command line; ``tests/testing/test_safety_fuzz.py`` runs it at CI size.
"""
