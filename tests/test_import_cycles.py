"""No import circle among rivervln's modules, inside a layer or across layers.

The layer contract (`lint-imports`) keeps the layers one-way; this keeps the modules one-way too. Every
import counts: at module top, inside a function, and under ``TYPE_CHECKING``. A package's ``__init__``
is the package's own node (grimp's view), so ``pkg/__init__.py`` importing ``pkg.sub`` while
``pkg.sub`` imports ``pkg`` is a circle as well.
"""
import grimp


def _import_graph() -> dict[str, set[str]]:
    graph = grimp.build_graph("rivervln", exclude_type_checking_imports=False, cache_dir=None)
    return {m: graph.find_modules_directly_imported_by(m) for m in graph.modules}


def strongly_connected_components(edges: dict[str, set[str]]) -> list[list[str]]:
    """Tarjan's algorithm, iterative (no recursion limit): the graph's strongly connected components."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    components: list[list[str]] = []
    for root in sorted(edges):
        if root in index:
            continue
        work = [(root, iter(sorted(edges.get(root, ()))))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            node, successors = work[-1]
            for succ in successors:
                if succ not in index:
                    index[succ] = low[succ] = len(index)
                    stack.append(succ)
                    on_stack.add(succ)
                    work.append((succ, iter(sorted(edges.get(succ, ())))))
                    break
                if succ in on_stack:
                    low[node] = min(low[node], index[succ])
            else:
                work.pop()
                if work:
                    parent = work[-1][0]
                    low[parent] = min(low[parent], low[node])
                if low[node] == index[node]:
                    component = []
                    while True:
                        member = stack.pop()
                        on_stack.discard(member)
                        component.append(member)
                        if member == node:
                            break
                    components.append(sorted(component))
    return components


def test_the_scc_search_finds_circles_and_only_circles():
    edges = {"a": {"b"}, "b": {"c"}, "c": {"a", "d"}, "d": {"e"}, "e": {"d"}, "f": {"a"}, "g": set()}
    found = sorted(strongly_connected_components(edges))
    assert found == [["a", "b", "c"], ["d", "e"], ["f"], ["g"]]


def test_no_import_circles():
    circles = [c for c in strongly_connected_components(_import_graph()) if len(c) > 1]
    assert not circles, "import circles (make each one-way):\n" + "\n".join(
        "  " + " <-> ".join(c) for c in sorted(circles))
