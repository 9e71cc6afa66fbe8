"""The message types rosidl derives from a ``.action`` or ``.srv`` file, as ``.msg`` texts (pure).

An action ``pkg/action/Name`` has no ``.msg`` file for the messages that travel on its topics
and services, yet they are real types (``ros2 topic list -t`` shows
``/navigate_to_pose/_action/feedback [glory_msgs/action/NavigateToPose_FeedbackMessage]``).
rosidl generates them from the three sections of ``Name.action`` (goal, result, feedback):

- ``Name_Goal``, ``Name_Result``, ``Name_Feedback``: the sections as written;
- ``Name_SendGoal_Request`` (``goal_id``, ``goal``), ``Name_SendGoal_Response`` (``accepted``,
  ``stamp``), ``Name_GetResult_Request`` (``goal_id``), ``Name_GetResult_Response`` (``status``,
  ``result``), ``Name_FeedbackMessage`` (``goal_id``, ``feedback``: the feedback topic);
- ``Name_SendGoal_Event``, ``Name_GetResult_Event``: the service introspection events
  (``info``, at most one ``request``, at most one ``response``).

A service ``pkg/srv/Name`` gives ``Name_Request``, ``Name_Response`` and ``Name_Event``. The
texts are the ones rosbag2's message definition source synthesizes for the same types (field
types written as in action_msgs' own files, e.g. ``unique_identifier_msgs/UUID``), so a bag's
schema reads the same in rosbag2, the ``mcap`` library's ROS 2 decoder and Foxglove.
"""

from __future__ import annotations

from dataclasses import dataclass

UUID = 'unique_identifier_msgs/UUID'
TIME = 'builtin_interfaces/Time'
EVENT_INFO = 'service_msgs/ServiceEventInfo'

#: action-derived suffixes, longest first (``_SendGoal_Request`` before ``_Request``)
ACTION_SUFFIXES = (
    '_SendGoal_Request',
    '_SendGoal_Response',
    '_SendGoal_Event',
    '_GetResult_Request',
    '_GetResult_Response',
    '_GetResult_Event',
    '_FeedbackMessage',
    '_Feedback',
    '_Goal',
    '_Result',
)
SERVICE_SUFFIXES = ('_Request', '_Response', '_Event')


@dataclass(frozen=True)
class DerivedType:
    """A derived type's name split into the interface it comes from and rosidl's suffix.

    interface: ``pkg/action/Name`` or ``pkg/srv/Name``; kind: ``action`` or ``srv``;
    suffix: e.g. ``_FeedbackMessage``.
    """

    interface: str
    kind: str
    suffix: str

    @property
    def package(self) -> str:
        return self.interface.split('/')[0]

    @property
    def name(self) -> str:
        """The interface's own name (``NavigateToPose``)."""
        return self.interface.split('/')[-1]


def parse_derived(msgtype: str) -> DerivedType | None:
    """``pkg/action/Name_Suffix`` or ``pkg/srv/Name_Suffix`` split; None for anything else."""
    parts = msgtype.split('/')
    if len(parts) != 3 or parts[1] not in ('action', 'srv'):
        return None
    suffixes = ACTION_SUFFIXES if parts[1] == 'action' else SERVICE_SUFFIXES
    for suffix in suffixes:
        if parts[2].endswith(suffix) and len(parts[2]) > len(suffix):
            base = parts[2][: -len(suffix)]
            return DerivedType(f'{parts[0]}/{parts[1]}/{base}', parts[1], suffix)
    return None


def split_sections(text: str) -> list[str]:
    """The sections of a ``.srv`` / ``.action`` file, split at the lines that are ``---``."""
    sections = ['']
    for line in text.splitlines():
        if line.strip() == '---':
            sections.append('')
        else:
            sections[-1] += line + '\n'
    return sections


def _event(service: str) -> str:
    return f'{EVENT_INFO} info\n{service}_Request[<=1] request\n{service}_Response[<=1] response\n'


def derived_texts(interface: str, definition: str) -> dict[str, str]:
    """Every type rosidl derives from ``interface`` (``pkg/action/Name`` or ``pkg/srv/Name``)
    whose file text is ``definition``: type name -> its ``.msg`` text.

    A ``.srv`` needs two sections, a ``.action`` three (ValueError otherwise).
    """
    kind = interface.split('/')[1]
    sections = split_sections(definition)
    if kind == 'srv':
        if len(sections) != 2:
            raise ValueError(f'{interface}: a .srv has 2 sections, this one {len(sections)}')
        return {
            f'{interface}_Request': sections[0],
            f'{interface}_Response': sections[1],
            f'{interface}_Event': _event(interface),
        }
    if kind != 'action':
        raise ValueError(f'{interface}: not an action or a service')
    if len(sections) != 3:
        raise ValueError(f'{interface}: a .action has 3 sections, this one {len(sections)}')
    i = interface
    return {
        f'{i}_Goal': sections[0],
        f'{i}_Result': sections[1],
        f'{i}_Feedback': sections[2],
        f'{i}_SendGoal_Request': f'{UUID} goal_id\n{i}_Goal goal\n',
        f'{i}_SendGoal_Response': f'bool accepted\n{TIME} stamp\n',
        f'{i}_SendGoal_Event': _event(f'{i}_SendGoal'),
        f'{i}_GetResult_Request': f'{UUID} goal_id\n',
        f'{i}_GetResult_Response': f'int8 status\n{i}_Result result\n',
        f'{i}_GetResult_Event': _event(f'{i}_GetResult'),
        f'{i}_FeedbackMessage': f'{UUID} goal_id\n{i}_Feedback feedback\n',
    }
