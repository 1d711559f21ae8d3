import os

from hypothesis import HealthCheck, settings

# Derandomized by default: the suite runs the same examples on every machine, so its time and
# verdict do not depend on the draw (a random pure-coordination example once kept the continuous
# simulator at rtol 1e-12 busy for over 15 minutes on a loaded machine). SWARM_HYPOTHESIS_EXPLORE=1
# draws new examples, to look for counterexamples.
settings.register_profile(
    "swarm",
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
    derandomize=not os.environ.get("SWARM_HYPOTHESIS_EXPLORE"),
)
settings.load_profile("swarm")
