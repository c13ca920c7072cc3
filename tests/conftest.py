"""What every test module shares: Hypothesis's settings and the order the suite runs in.

- Hypothesis: no per-example deadline and no "too slow" health check, in every
  property test (the ``ci`` profile, loaded here). Both are wall-clock bounds, and
  an example's outcome must not depend on how busy the machine is.
- Order: the modules that hold a test marked ``slow`` run first, each module whole
  (``--dist loadscope`` in pyproject.toml keeps a module on one pytest-xdist worker,
  so its module-scoped fixtures are built once). The long modules start at once and
  the short ones fill in behind them, so the workers finish together.
"""

from hypothesis import HealthCheck, settings

settings.register_profile("ci", deadline=None, suppress_health_check=[HealthCheck.too_slow])
settings.load_profile("ci")


def pytest_collection_modifyitems(config, items):
    slow_modules = {item.module.__name__ for item in items
                    if item.get_closest_marker("slow") is not None and getattr(item, "module", None) is not None}

    def module_name(item):
        return getattr(getattr(item, "module", None), "__name__", "")

    # A stable sort: within each half the collection order, and so each module's own order, stays.
    items.sort(key=lambda item: module_name(item) not in slow_modules)
