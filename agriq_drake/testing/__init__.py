"""Test tools: the link fault injectors and the safety fuzz oracle.

Tests, benchmarks and the builders' optional fault-injection path
(``MakeSimulation(..., faults=...)`` and ``MakeLcmSimulation(..., faults=...)``, which import
the injectors only when given faults) use them; no other product module imports this package.

- :mod:`~agriq_drake.testing.link_faults`: :class:`LinkFaults` and their seeded draw per message;
- :mod:`~agriq_drake.testing.lcm_fault_injector`: :class:`LcmFaultInjector`, the faulty LCM link;
- :mod:`~agriq_drake.testing.port_fault_injector`: :class:`PortFaultInjector`, the same faults
  between the controller and a simulated station wired directly;
- :mod:`~agriq_drake.testing.fuzz`: the malformed-input campaign's oracle (docs/safety.md rule 5),
  whose command line is ``benchmarks/safety_fuzz.py``.
"""
