"""
Read a ROS 2 parameter file (``--params-file``) and say in one line what is wrong with it.

rcl parses the file when ``rclpy.init`` runs and refuses a bad one with an ``RCLError``
("Couldn't parse params file: ... Error: Sequences cannot be key at line 1, at
/project/src/parser.c:...") and a traceback; it also accepts some files that set nothing
at all (an empty file, a scalar document) or drop what they say (a list of maps). This
module checks a file the same way first (:func:`load_params_file`), at least as strictly as
rcl (a property test holds it to that), and names the file, the place and the mistake:

    params file bad.yaml: invalid YAML at line 2, column 3: expected <block end>, but ...
    params file gains.yaml: /**: parameter gains.kp mixes integers and floats ([1, 2.5])

The format is rcl's: a map of node names (or namespaces holding node names, ``/**``
wildcards) each with a ``ros__parameters`` map; nested maps give dotted names
(``gains: {kp: 1.0}`` is ``gains.kp``); a value is a bool, an integer, a float, a string
or a list of one of those. ROS-free.
"""

from dataclasses import dataclass, field
import math
import os
import re

import yaml

from flexarm_control.user_errors import describe_os_error, UsageError

PARAMETERS_KEY = 'ros__parameters'


class ParamsFileError(UsageError):
    """A parameter file that cannot be read or is not one rcl would take."""


@dataclass
class ParamsFile:
    """
    A parameter file's content.

    Attributes
    ----------
    path : str
        The file as given.
    sections : dict
        ``{node key: {dotted parameter name: value}}``; a node key as written in the
        file, namespaces joined (``/ns/node``, ``/**``).

    """

    path: str
    sections: dict = field(default_factory=dict)

    def names(self):
        """Return every parameter name any section sets."""
        return {name for params in self.sections.values() for name in params}


class _NoAliasLoader(yaml.SafeLoader):
    """The safe loader, refusing anchors and aliases as rcl does (it will not alias)."""

    def compose_node(self, parent, index):
        event = self.peek_event()
        if isinstance(event, yaml.AliasEvent) or getattr(event, 'anchor', None) is not None:
            raise yaml.MarkedYAMLError(
                problem='anchors and aliases (&name, *name) are not supported by ROS '
                'parameter files', problem_mark=event.start_mark)
        return super().compose_node(parent, index)


_TRUE = {'Y', 'y', 'yes', 'Yes', 'YES', 'true', 'True', 'TRUE', 'on', 'On', 'ON'}
_FALSE = {'N', 'n', 'no', 'No', 'NO', 'false', 'False', 'FALSE', 'off', 'Off', 'OFF'}
_SPECIAL_FLOATS = {'.nan': math.nan, '.NaN': math.nan, '.NAN': math.nan}
for _sign, _factor in (('', 1.0), ('+', 1.0), ('-', -1.0)):
    for _inf in ('.inf', '.Inf', '.INF'):
        _SPECIAL_FLOATS[_sign + _inf] = _factor * math.inf
# C's strtol(value, &end, 0) consuming the whole text: decimal, 0x hex, 0 octal.
_INTEGER = re.compile(r'[+-]?(0[xX][0-9a-fA-F]+|0[0-7]*|[1-9][0-9]*)')
# C's strtod consuming the whole text (decimal and hex floats, inf, infinity, nan).
_FLOAT = re.compile(r'[+-]?((\d+\.?\d*|\.\d+)([eE][+-]?\d+)?|0[xX]([0-9a-fA-F]+\.?[0-9a-fA-F]*'
                    r'|\.[0-9a-fA-F]+)([pP][+-]?\d+)?|[iI][nN][fF]([iI][nN][iI][tT][yY])?'
                    r'|[nN][aA][nN](\([0-9A-Za-z_]*\))?)')


def scalar_value(text, quoted):
    """
    Return a scalar of a parameter file as rcl types it (rcl_yaml_param_parser's rules).

    Quoted: a string. Otherwise, in this order: one of rcl's bool words (``yes``,
    ``On``, ``n``...), an integer as C's ``strtol`` reads it (``0x1f``, ``010`` octal), a
    float as ``strtod`` reads it (``1e3``, ``.inf``, ``nan``), else a string. Out of range
    numbers are strings, as rcl's ``errno`` check makes them.
    """
    if quoted:
        return text
    if text in _TRUE:
        return True
    if text in _FALSE:
        return False
    match = _INTEGER.fullmatch(text)
    if match:
        digits = match.group(1)
        base = 16 if digits[:2] in ('0x', '0X') else 8 if digits[:1] == '0' and \
            len(digits) > 1 else 10
        value = int(digits, base) * (-1 if text.startswith('-') else 1)
        if -2 ** 63 <= value < 2 ** 63:
            return value
    if text in _SPECIAL_FLOATS:
        return _SPECIAL_FLOATS[text]
    if _FLOAT.fullmatch(text):
        hexadecimal = 'x' in text.lower()
        value = float.fromhex(text) if hexadecimal else float(text)
        if math.isinf(value) and 'inf' not in text.lower():
            return text  # overflow (ERANGE): rcl keeps the text
        if value == 0.0 and not hexadecimal and re.search('[1-9]', re.split('[eE]', text)[0]):
            return text  # underflow (ERANGE)
        return value
    return text


def _kind(value):
    if isinstance(value, bool):
        return 'bool'
    if isinstance(value, int):
        return 'integer'
    if isinstance(value, float):
        return 'float'
    if isinstance(value, str):
        return 'string'
    if isinstance(value, (list, tuple)):
        return 'list'
    if isinstance(value, dict):
        return 'map'
    return type(value).__name__


def _short(value, limit=60):
    text = repr(value)
    return text if len(text) <= limit else text[:limit - 3] + '...'


def _line(node):
    return f'line {node.start_mark.line + 1}: '


def _value(where, name, node):
    """Return a value node's parameter value, or raise naming ``name`` and the line."""
    if isinstance(node, yaml.ScalarNode):
        if node.style is None and node.value == '':
            raise ParamsFileError(f'{_line(node)}{where}parameter {name} has no value')
        return scalar_value(node.value, node.style in ("'", '"'))
    if isinstance(node, yaml.MappingNode):
        raise ParamsFileError(f'{_line(node)}{where}parameter {name}: a map here')
    values, kinds = [], []
    for item in node.value:
        if not isinstance(item, yaml.ScalarNode):
            kind = 'list' if isinstance(item, yaml.SequenceNode) else 'map'
            raise ParamsFileError(f'{_line(item)}{where}parameter {name}: a list may hold '
                                  f'only bools, integers, floats or strings, not a {kind}')
        if item.style is None and item.value == '':
            raise ParamsFileError(f'{_line(item)}{where}parameter {name}: a list item has '
                                  'no value')
        values.append(scalar_value(item.value, item.style in ("'", '"')))
        kinds.append(_kind(values[-1]))
    distinct = set(kinds)
    if distinct == {'integer', 'float'}:
        raise ParamsFileError(f'{_line(node)}{where}parameter {name} mixes integers and '
                              f'floats ({_short(values)}): write every number with a '
                              'decimal point')
    if len(distinct) > 1:
        raise ParamsFileError(f'{_line(node)}{where}parameter {name} mixes '
                              f'{" and ".join(sorted(distinct))} values ({_short(values)}): '
                              'a list holds one type')
    return values


def _key(node):
    if not isinstance(node, yaml.ScalarNode):
        raise ParamsFileError(f'{_line(node)}a list or a map as a key')
    return node.value


def _flatten(where, prefix, mapping, out):
    for key_node, value_node in mapping.value:
        name = f'{prefix}{_key(key_node)}'
        if isinstance(value_node, yaml.MappingNode):
            _flatten(where, f'{name}.', value_node, out)
        else:
            out[name] = _value(where, name, value_node)


def _sections(node_key, mapping, out):
    """Collect the ``ros__parameters`` maps under ``mapping`` (a node or a namespace)."""
    label = node_key or '(top level)'
    pairs = [(_key(k), v) for k, v in mapping.value]
    keys = [k for k, _ in pairs]
    if PARAMETERS_KEY in keys:
        for key, value in pairs:
            if key != PARAMETERS_KEY:
                raise ParamsFileError(f'{_line(value)}{label}: {key} is beside '
                                      f'{PARAMETERS_KEY} (a node\'s parameters go under '
                                      f'{PARAMETERS_KEY})')
        for key, params in pairs:
            if not isinstance(params, yaml.MappingNode):
                text = _short(params.value) if isinstance(params, yaml.ScalarNode) \
                    and params.value else 'nothing' if isinstance(params, yaml.ScalarNode) \
                    else 'a list'
                raise ParamsFileError(f'{_line(params)}{label}: {PARAMETERS_KEY} must be a '
                                      f'map of parameters (got {text})')
            flat = {}
            _flatten(f'{label}: ', '', params, flat)
            out.setdefault(node_key, {}).update(flat)
        return
    for key, value in pairs:
        child = f'{node_key}/{key}' if node_key and not key.startswith('/') else \
            f'{node_key}{key}'
        if not isinstance(value, yaml.MappingNode):
            text = value.value if isinstance(value, yaml.ScalarNode) else 'a list'
            raise ParamsFileError(f'{_line(value)}{child}: {_short(text)} is not under '
                                  f'{PARAMETERS_KEY} (a parameter goes under '
                                  f'<node>: {PARAMETERS_KEY}:)')
        _sections(child, value, out)


def _decode(path, data):
    try:
        return data.decode('utf-8')
    except UnicodeDecodeError as exc:
        raise ParamsFileError(f'params file {path}: not a text file (byte {exc.start} is '
                              'not UTF-8)') from None


def parse_params_text(text, path='<text>'):
    """
    Parse a parameter file's text; return a :class:`ParamsFile`.

    Raises
    ------
    ParamsFileError
        One line naming ``path`` and what is wrong (syntax with line and column).

    """
    try:
        documents = list(yaml.compose_all(text, Loader=_NoAliasLoader))
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        where = f' at line {mark.line + 1}, column {mark.column + 1}' if mark else ''
        problem = ' '.join(str(exc.problem or exc.context or 'syntax error').split())
        raise ParamsFileError(f'params file {path}: invalid YAML{where}: {problem}') \
            from None
    except (yaml.YAMLError, ValueError, TypeError, RecursionError) as exc:
        raise ParamsFileError(f'params file {path}: invalid YAML: '
                              f'{" ".join(str(exc).split())}') from None
    out = ParamsFile(os.fspath(path))
    try:
        for doc in documents:
            if doc is None or (isinstance(doc, yaml.ScalarNode) and doc.value == ''):
                continue
            if not isinstance(doc, yaml.MappingNode):
                raise ParamsFileError(f'{_line(doc)}the file is not a map of node names to '
                                      f'{PARAMETERS_KEY}')
            _sections('', doc, out.sections)
    except ParamsFileError as exc:
        raise ParamsFileError(f'params file {path}: {exc}') from None
    except RecursionError:
        raise ParamsFileError(f'params file {path}: nested too deeply') from None
    if not out.sections:
        raise ParamsFileError(f'params file {path}: no {PARAMETERS_KEY} section (the file '
                              'sets no parameter)')
    return out


def load_params_file(path):
    """
    Read and check the parameter file ``path``; return a :class:`ParamsFile`.

    Raises
    ------
    ParamsFileError
        If the file is missing, a folder, unreadable, not text, not YAML or not a
        parameter file: one line naming it and what is wrong.

    """
    try:
        with open(path, 'rb') as f:
            data = f.read()
    except OSError as exc:
        raise ParamsFileError(f'params file {describe_os_error(exc, path)}') from None
    return parse_params_text(_decode(path, data), path)


def params_file_arguments(argv):
    """
    Return the ``--params-file`` paths in the ROS arguments of ``argv``.

    ROS arguments are those between ``--ros-args`` and ``--`` (or the end), as rcl reads
    them; a ``--params-file`` without a path is left to rcl to refuse.
    """
    files = []
    inside = False
    argv = list(argv or ())
    i = 0
    while i < len(argv):
        arg = argv[i]
        if arg == '--ros-args':
            inside = True
        elif arg == '--' and inside:
            inside = False
        elif inside and arg == '--params-file' and i + 1 < len(argv):
            files.append(argv[i + 1])
            i += 1
        i += 1
    return files
