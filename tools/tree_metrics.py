"""Issue 23's tree figures, measured on the non-test Python under glory_ws/src.

Prints files over 500 lines, functions over 80 lines, the size of `Planner` and `run_mission`,
comparisons with ``'paper'``, the node modules' sizes, ``fmt: skip`` lines, ``sys.path``
inserts and private names (``_name``) that one module takes from another, so a before/after
comparison is one command:

    python3 tools/tree_metrics.py [--root glory_ws/src] [--list]
"""

from __future__ import annotations

import argparse
import ast
import pathlib
import re

FILE_LIMIT = 500
FUNCTION_LIMIT = 80
NODE_LIMIT = 300


def source_files(root: pathlib.Path) -> list[pathlib.Path]:
    """Non-test Python files under ``root`` (no ``test`` directory, no build output)."""
    out = []
    for path in sorted(root.rglob('*.py')):
        parts = set(path.relative_to(root).parts)
        if parts & {'test', 'tests', 'build', 'install', 'log'}:
            continue
        out.append(path)
    return out


def is_paper_comparison(node: ast.AST) -> bool:
    """True for ``x == 'paper'`` / ``'paper' != x`` / ``x in ('paper', ...)``."""
    if not isinstance(node, ast.Compare):
        return False
    operands = [node.left, *node.comparators]
    for operand in operands:
        if isinstance(operand, ast.Constant) and operand.value == 'paper':
            return True
        if isinstance(operand, (ast.Tuple, ast.List, ast.Set)):
            if any(isinstance(e, ast.Constant) and e.value == 'paper' for e in operand.elts):
                return True
    return False


def private_imports(tree: ast.AST) -> list[tuple[int, str]]:
    """(line, 'module._name') of each private name ``tree`` takes from another module of the
    tree (a relative or ``glory_*`` one): a ``from M import _name`` or ``M._name`` with ``M``
    an imported module (dunders excepted; the standard library's are not counted)."""
    out = []
    modules: dict[str, str] = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                if a.name.startswith('glory_'):
                    modules[a.asname or a.name.split('.')[0]] = a.name
        elif isinstance(node, ast.ImportFrom):
            src = '.' * node.level + (node.module or '')
            if not (node.level or src.startswith('glory_')):
                continue
            for a in node.names:
                if a.name.startswith('_') and not a.name.startswith('__'):
                    out.append((node.lineno, f'{src}.{a.name}'))
                else:
                    modules.setdefault(a.asname or a.name, f'{src}.{a.name}')
    for node in ast.walk(tree):
        if (
            isinstance(node, ast.Attribute)
            and isinstance(node.value, ast.Name)
            and node.value.id in modules
            and node.attr.startswith('_')
            and not node.attr.startswith('__')
        ):
            out.append((node.lineno, f'{modules[node.value.id]}.{node.attr}'))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--root', default='glory_ws/src')
    ap.add_argument('--list', action='store_true', help='list each offender')
    args = ap.parse_args()
    root = pathlib.Path(args.root)
    big_files, long_functions, paper, nodes, private = [], [], [], [], []
    fmt_skip = 0
    sys_path = []
    planner_lines = run_mission_lines = None
    total = 0
    for path in source_files(root):
        text = path.read_text()
        n_lines = len(text.splitlines())
        total += n_lines
        rel = path.relative_to(root)
        if n_lines > FILE_LIMIT:
            big_files.append((n_lines, rel))
        if path.name.endswith('_node.py'):
            nodes.append((n_lines, rel))
        tree = ast.parse(text)
        for node in ast.walk(tree):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                length = node.end_lineno - node.lineno + 1
                if length > FUNCTION_LIMIT:
                    long_functions.append((length, f'{rel}:{node.lineno} {node.name}'))
                if node.name == 'run_mission':
                    run_mission_lines = length
            if isinstance(node, ast.ClassDef) and node.name == 'Planner':
                planner_lines = node.end_lineno - node.lineno + 1
            if is_paper_comparison(node):
                paper.append(f'{rel}:{node.lineno}')
        private += [f'{rel}:{line} {name}' for line, name in private_imports(tree)]
    for path in [*pathlib.Path('.').glob('**/*.py')]:
        if '.venv' in path.parts or 'build' in path.parts:
            continue
        try:
            text = path.read_text()
        except (OSError, UnicodeDecodeError):
            continue
        fmt_skip += sum(1 for line in text.splitlines() if re.search(r'#\s*fmt:\s*skip', line))
        for i, line in enumerate(text.splitlines(), 1):
            if re.search(r'sys\.path\.(insert|append)', line) and 'tree_metrics' not in path.name:
                sys_path.append(f'{path}:{i}')
    over_nodes = [n for n in nodes if n[0] > NODE_LIMIT]
    print(f'non-test Python under {root}: {total} lines')
    print(f'files over {FILE_LIMIT} lines: {len(big_files)}')
    print(f'functions over {FUNCTION_LIMIT} lines: {len(long_functions)}')
    print(f'Planner class: {planner_lines} lines; run_mission: {run_mission_lines} lines')
    print(f"comparisons with 'paper': {len(paper)}")
    print(
        f'*_node.py modules: {len(nodes)}, largest {max(nodes)[0] if nodes else 0} lines, '
        f'{len(over_nodes)} over {NODE_LIMIT}'
    )
    print(f'fmt: skip lines (whole repo): {fmt_skip}')
    print(f'sys.path inserts (whole repo): {len(sys_path)}')
    print(f'private names taken from another module: {len(private)}')
    if args.list:
        for title, rows in (
            ('files', sorted(big_files, reverse=True)),
            ('functions', sorted(long_functions, reverse=True)),
            ('nodes', sorted(nodes, reverse=True)),
        ):
            print(f'-- {title}')
            for n, where in rows:
                print(f'  {n:5d} {where}')
        print('-- paper comparisons')
        for where in paper:
            print(f'  {where}')
        print('-- sys.path')
        for where in sys_path:
            print(f'  {where}')
        print('-- private names from another module')
        for where in private:
            print(f'  {where}')


if __name__ == '__main__':
    main()
