"""The documents do not drift from the code: links resolve, named parameters and names exist.

- every relative link in a tracked Markdown file, and every ``docs/*.md`` path named in any
  tracked file, points at a file of the repo;
- every ``name:=value`` in the README and docs sets a parameter that some node declares (the
  params YAMLs, which each package's config test ties to its node's table);
- every back-quoted snake_case name in the docs occurs somewhere in the code, config or
  messages (a renamed parameter or field leaves its old name here), except the few names of
  other projects listed below.
"""

from __future__ import annotations

from pathlib import Path
import re
import subprocess

import pytest
import yaml

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[2]
# Names of other projects that the docs mention on purpose.
FOREIGN = {
    'camera_info_manager',  # ROS package
    'focus_automatic_continuous',  # V4L2 control
    'prev_status',  # a frame field of protocol v1 (firmware name is prevStatus)
}
# Placeholders in usage lines (`-p name:=value`).
PLACEHOLDERS = {'key', 'name'}
CODE_SUFFIXES = (
    '.py',
    '.yaml',
    '.yml',
    '.msg',
    '.srv',
    '.action',
    '.c',
    '.h',
    '.sh',
    '.xml',
    '.json',
    '.cfg',
    '.txt',
    '.toml',
    '.ini',
    'Makefile',
    'Dockerfile',
)


def _tracked() -> list[Path]:
    out = subprocess.run(
        ['git', 'ls-files', '--cached', '--others', '--exclude-standard'],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=True,
    ).stdout.split()
    return [ROOT / f for f in out if (ROOT / f).is_file()]


def _docs() -> list[Path]:
    return [p for p in _tracked() if p.suffix == '.md']


def _declared_parameters() -> set[str]:
    names = {'use_sim_time'}
    for path in ROOT.glob('glory_ws/src/*/config/*.yaml'):
        data = yaml.safe_load(path.read_text()) or {}
        if not isinstance(data, dict):
            continue
        for section in data.values():
            if isinstance(section, dict) and isinstance(section.get('ros__parameters'), dict):
                names.update(section['ros__parameters'])
    return names


def test_every_link_and_named_doc_exists():
    missing = []
    for doc in _docs():
        for target in re.findall(r'\]\(([^)#\s]+)(?:#[^)]*)?\)', doc.read_text()):
            if re.match(r'[a-z]+://', target) or target.startswith('mailto:'):
                continue
            if not (doc.parent / target).exists():
                missing.append(f'{doc.relative_to(ROOT)} links {target}')
    for path in _tracked():
        if path.suffix not in ('.md', '.py', '.txt', '.yaml', '.sh') and path.name != 'Makefile':
            continue
        for target in re.findall(r'(?<![\w./-])(docs/[\w./-]+\.md)', path.read_text()):
            if not (ROOT / target).exists():
                missing.append(f'{path.relative_to(ROOT)} names {target}')
    assert not missing, '\n'.join(missing)


def test_every_parameter_set_in_the_docs_is_declared_by_a_node():
    declared = _declared_parameters() | PLACEHOLDERS
    unknown = []
    for doc in _docs():
        for i, line in enumerate(doc.read_text().splitlines(), 1):
            for name in re.findall(r'(?<![\w-])([a-z][a-z0-9_]*):=', line):
                if name not in declared:
                    unknown.append(f'{doc.relative_to(ROOT)}:{i}: {name}')
    assert not unknown, '\n'.join(unknown)


def test_every_snake_case_name_in_the_docs_exists_in_the_code():
    words: set[str] = set()
    for path in _tracked():
        if path.name.endswith(CODE_SUFFIXES):
            words.update(re.findall(r'[A-Za-z_][A-Za-z0-9_]*', path.read_text(errors='ignore')))
    dangling = []
    for doc in _docs():
        for i, line in enumerate(doc.read_text().splitlines(), 1):
            for quoted in re.findall(r'`([^`]+)`', line):
                for name in re.findall(
                    r'(?<![\w/.-])([a-z][a-z0-9]*(?:_[a-z0-9]+)+)(?![\w/.-])', quoted
                ):
                    if name not in words and name not in FOREIGN:
                        dangling.append(f'{doc.relative_to(ROOT)}:{i}: {name}')
    assert not dangling, '\n'.join(dangling)
