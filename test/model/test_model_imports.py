"""model/ imports: no cycle between its modules and no import inside a function (ast, static).

A lazy import hides a circle (a module that needs another which needs it back); each
intra-model import is at the top of its module, and the graph they make has no cycle.
"""

import ast

from helpers import ROOT

MODEL = ROOT / 'orthowrist_ros' / 'model'
PACKAGE = 'orthowrist_ros.model'


def _target(node: ast.AST, module: str):
    # The model modules an import statement of `module` names (none for other packages).
    names = []
    if isinstance(node, ast.ImportFrom):
        if node.level:
            base = module.split('.')[:-node.level]
            where = '.'.join(base + ([node.module] if node.module else []))
        else:
            where = node.module or ''
        if where == PACKAGE:  # from . import kinematics
            names = [f'{PACKAGE}.{a.name}' for a in node.names]
        elif where.startswith(PACKAGE + '.'):
            names = [where]
    elif isinstance(node, ast.Import):
        names = [a.name for a in node.names if a.name.startswith(PACKAGE + '.')]
    return [n for n in names if (MODEL / (n.split('.')[-1] + '.py')).exists()]


def _imports():
    # {module: set of model modules it imports, anywhere}, [(module, line) of those not at
    # its top].
    graph, lazy = {}, []
    for path in sorted(MODEL.glob('*.py')):
        module = f'{PACKAGE}.{path.stem}'
        tree = ast.parse(path.read_text())
        top = set(id(n) for n in tree.body)
        graph[module] = set()
        for node in ast.walk(tree):
            targets = _target(node, module) if isinstance(node, (ast.Import,
                                                                 ast.ImportFrom)) else []
            if not targets:
                continue
            graph[module].update(targets)
            if id(node) not in top:
                lazy.append((module, node.lineno))
    return graph, lazy


def _cycle(graph):
    # A cycle of the graph as a list of modules, or None (depth first, three colours).
    state, stack = {}, []

    def visit(node):
        state[node] = 'open'
        stack.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 'open':
                return stack[stack.index(nxt):] + [nxt]
            if nxt not in state:
                found = visit(nxt)
                if found:
                    return found
        stack.pop()
        state[node] = 'done'
        return None

    for node in sorted(graph):
        if node not in state:
            found = visit(node)
            if found:
                return found
    return None


def test_model_imports_its_modules_at_the_top_only():
    _, lazy = _imports()
    assert lazy == [], f'imports of model modules inside a function or block: {lazy}'


def test_the_model_import_graph_has_no_cycle():
    graph, _ = _imports()
    assert f'{PACKAGE}.dynamics' in graph[f'{PACKAGE}.tool_trajectory']  # the walk sees edges
    assert _cycle(graph) is None, ' -> '.join(_cycle(graph))


def test_the_cycle_finder_finds_a_cycle():
    assert _cycle({'a': {'b'}, 'b': {'c'}, 'c': {'a'}, 'd': {'a'}}) == ['a', 'b', 'c', 'a']
    assert _cycle({'a': {'b'}, 'b': set(), 'c': {'a', 'b'}}) is None
