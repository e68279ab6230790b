"""
The layers of docs/architecture.md hold: no import runs upward, no modules import in a cycle.

Every module of ``flexarm_control`` and ``flexarm_plants`` is parsed (ast, nothing is
imported) and each of its imports is an edge, at module level or inside a function alike
(a lazy import is still a dependency): ``import a.b.c`` and ``from a.b import c`` depend on
the module ``a.b.c`` (or on ``a.b`` where ``c`` is a name in it) and on the packages
above it, whose ``__init__`` Python runs first. A module's layer is that of the longest
prefix in :data:`LAYERS`; an edge from a lower layer to a higher one is an upward import.

No cycle is allowed (the last one, ``experiments.runner`` <-> ``experiments.ros_run``,
went with ``runner.run_many``: runs execute through ``flexarm_control.cluster``).
"""

import ast
import os

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PACKAGES = ('flexarm_control', 'flexarm_plants')

#: Lowest first; a module may import its own layer and those before it.
LAYERS = (
    ('foundation', ('flexarm_control', 'flexarm_control.timing', 'flexarm_control.realtime',
                    'flexarm_control.provenance')),
    ('cluster', ('flexarm_control.cluster',)),
    ('math', ('flexarm_control.trajectories', 'flexarm_control.design',
              'flexarm_control.controllers', 'flexarm_control.trajectory_action')),
    ('plants', ('flexarm_plants',)),
    ('ros_interface', ('flexarm_control.ros_interface',)),
    # The container formats know nothing of decoding, alignment or statistics.
    ('bag storage', ('flexarm_control.evaluation.storage', 'flexarm_control.evaluation.errors')),
    ('evaluation', ('flexarm_control.evaluation',)),
    ('experiments', ('flexarm_control.experiments',)),
    ('nodes', ('flexarm_control.nodes', 'flexarm_plants.nodes')),
    ('cli', ('flexarm_control.cli',)),
)

#: Known cycles allowed by name (none).
ALLOWED_CYCLES = ()


def _modules():
    """Return ``{module name: path}`` of every module of the packages."""
    found = {}
    for package in PACKAGES:
        for folder, _, files in os.walk(os.path.join(ROOT, package)):
            for name in files:
                if name.endswith('.py'):
                    path = os.path.join(folder, name)
                    dotted = os.path.relpath(path, ROOT)[:-3].replace(os.sep, '.')
                    found[dotted[:-len('.__init__')] if name == '__init__.py'
                          else dotted] = path
    return found


def _imported_names(module, path):
    """Yield the dotted names a module imports (relative imports resolved)."""
    is_package = path.endswith('__init__.py')
    with open(path, encoding='utf-8') as f:
        tree = ast.parse(f.read(), path)
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            yield from (alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                parts = module.split('.')
                base = parts[:len(parts) - node.level + (1 if is_package else 0)]
                origin = '.'.join(base + ([node.module] if node.module else []))
            else:
                origin = node.module
            yield origin
            yield from (f'{origin}.{alias.name}' for alias in node.names)


def import_graph():
    """Return ``{module: set of project modules it imports}``."""
    modules = _modules()
    graph = {}
    for module, path in modules.items():
        edges = set()
        for name in _imported_names(module, path):
            if name.split('.')[0] not in PACKAGES:
                continue
            while name not in modules and '.' in name:  # an attribute, not a module
                name = name.rsplit('.', 1)[0]
            parts = name.split('.')
            edges.update('.'.join(parts[:k]) for k in range(1, len(parts) + 1)
                         if '.'.join(parts[:k]) in modules)
        edges.discard(module)
        # A module's own parent packages run before it; they are not its imports.
        edges.difference_update('.'.join(module.split('.')[:k])
                                for k in range(1, module.count('.') + 1))
        graph[module] = edges
    return graph


def layer_of(module):
    """Return the index in :data:`LAYERS` of the longest prefix naming ``module``."""
    best, rank = -1, None
    for index, (_, prefixes) in enumerate(LAYERS):
        for prefix in prefixes:
            if (module == prefix or module.startswith(prefix + '.')) and len(prefix) > best:
                best, rank = len(prefix), index
    assert rank is not None, f'{module} is in no layer of LAYERS'
    return rank


def cycles(graph):
    """Return the strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on_stack, found = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = set()
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.add(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(frozenset(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def test_no_import_runs_upward():
    graph = import_graph()
    upward = sorted(
        f'{a} ({LAYERS[layer_of(a)][0]}) -> {b} ({LAYERS[layer_of(b)][0]})'
        for a, targets in graph.items() for b in targets if layer_of(b) > layer_of(a))
    assert not upward, 'upward imports (see docs/architecture.md):\n' + '\n'.join(upward)


def test_no_import_cycle_but_the_known_one():
    found = cycles(import_graph())
    unexpected = [sorted(c) for c in found if c not in ALLOWED_CYCLES]
    assert not unexpected, f'import cycles: {unexpected}'
    gone = [sorted(c) for c in ALLOWED_CYCLES if c not in found]
    assert not gone, f'no longer a cycle, remove it from ALLOWED_CYCLES: {gone}'


def test_the_walk_sees_lazy_and_relative_imports():
    graph = import_graph()
    # execution imports ros_run inside ros_run() only; trajectories/arm6 uses relative imports.
    assert 'flexarm_control.experiments.ros_run' in \
        graph['flexarm_control.experiments.execution']
    assert 'flexarm_control.trajectories.profiles' in graph['flexarm_control.trajectories.arm6']
    assert layer_of('flexarm_plants.nodes.plant_simulator') > layer_of('flexarm_plants.cmm_axis')
    assert 'flexarm_control.evaluation.storage' in graph['flexarm_control.evaluation.bag_source']
    assert layer_of('flexarm_control.evaluation.storage.mcap_file') < \
        layer_of('flexarm_control.evaluation.joint_series')
