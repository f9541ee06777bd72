"""The orchestrator's modules import one another without a cycle, type-only imports included,
and the engine imports nothing of the policies (the caller gives an Episode its Policy)."""

import pytest

grimp = pytest.importorskip("grimp")


@pytest.fixture(scope="module")
def graph():
    return grimp.build_graph("orchestrator", include_external_packages=False, exclude_type_checking_imports=False)


def test_no_import_cycle_inside_the_orchestrator(graph):
    cycles = sorted(
        (importer, imported)
        for importer in graph.modules
        for imported in graph.find_modules_directly_imported_by(importer)
        if graph.chain_exists(importer=imported, imported=importer)
    )
    assert cycles == []


def test_the_engine_imports_no_policy(graph):
    assert graph.find_shortest_chain(importer="orchestrator.engine", imported="orchestrator.policies") is None
    assert not graph.chain_exists(importer="orchestrator.engine", imported="orchestrator.policies", as_packages=True)
