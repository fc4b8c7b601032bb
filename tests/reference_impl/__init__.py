"""The learner as it was before the fast path (dense layers with scatter softmax, two
online forwards per Double-DQN target, train/eval flips): kept verbatim, imports aside,
as the reference ``tests/test_fast_learner.py`` checks the fast learner against. Not
part of the package; do not optimise it."""
