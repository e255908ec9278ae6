"""Session fixtures. `build_root` is one build cache for the whole pytest run: a generated
controller (configuration, name, precision) is compiled once per run, whatever the test
modules that use it (build/cbuild.py caches a library by the hash of its sources)."""
import pytest


@pytest.fixture(scope="session")
def build_root(tmp_path_factory):
    return tmp_path_factory.mktemp("controllers")
