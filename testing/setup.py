"""The Glory test harness and the helpers that tests and bench share (installed by `make setup`,
editable; not a ROS package)."""

from setuptools import setup

setup(
    name='glory_testing',
    version='0.1.0',
    packages=['glory_testing'],
    description='Glory test harness: real node processes in isolated DDS domains',
)
