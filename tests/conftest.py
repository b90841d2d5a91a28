import os

from hypothesis import settings

# Deterministic examples on CI (CI=true), fresh ones on a developer's machine; no deadline, since the
# 2-core machine's timing is noisy and these are correctness tests, not timing tests.
settings.register_profile("ci", derandomize=True, deadline=None, max_examples=60, print_blob=True)
settings.register_profile("dev", deadline=None, max_examples=60)
settings.load_profile("ci" if os.environ.get("CI") else "dev")
