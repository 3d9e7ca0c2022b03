import os
import tempfile

# One kernel/start cache for the whole test session, outside the user's ~/.cache.
os.environ.setdefault("COOPWS_CACHE", os.path.join(tempfile.gettempdir(), "coopws-test-cache"))
# Arms run the kernels every arm of their kind shares (6-joint pose, 3-joint and planar 2-joint
# position arms): one compile for the suite, not one per arm.
# tests/test_tiers.py shows the specialised kernels give the same endpoints and tests the choice.
os.environ.setdefault("COOPWS_KERNELS", "shared")

# `make test` hands whole files to its two workers in collection order (--no-loadscope-reorder):
# the heaviest first, so that none of them starts last and runs alone while the other worker idles.
# The order is a warm clean-clone run's per-file seconds (--durations=0 summed per file, less what
# the vectorised oracles saved since; BENCHMARKS.md, session 16); files not listed follow in their
# usual order, the longest of them under 10 s.
HEAVIEST_FIRST = (
    "test_site.py",
    "test_readme.py",
    "test_solver.py",
    "test_study.py",
    "test_pose.py",
    "test_pose_failure.py",
    "test_viewer.py",
    "test_singular_endgame.py",
    "test_meshes.py",
    "test_cli.py",
    "test_pair_collisions.py",
    "test_pose_coupled.py",
    "test_shared_kernels.py",
    "test_cluster.py",
    "test_pose_study.py",
    "test_caches.py",
    "test_urdf.py",
    "test_real_arms.py",
    "test_newcomer.py",
    "test_reach.py",
    "test_packaging.py",
    "test_postfailure_oracle.py",
    "test_general_arms.py",
    "test_collisions.py",
    "test_pose_collisions.py",
    "test_pose_study_collisions.py",
    "test_tiers.py",
    "test_helpers.py",
    "test_study_collisions.py",
)


def pytest_collection_modifyitems(config, items):
    rank = {name: i for i, name in enumerate(HEAVIEST_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))  # stable: the rest keep order
