from setuptools import find_packages, setup

package_name = 'glory_cli'

# No console_scripts and no script named ros2: on a real ROS 2 install ros2cli owns `ros2`.
# `make setup` writes .venv/bin/ros2 from launcher/ros2.in (a launcher that hands over to a real
# ros2cli when one is present).
setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='Glory developers',
    maintainer_email='dev@glory.invalid',
    description='A ros2cli-compatible `ros2` command for installs without ros2cli (pip wheels).',
    license='Apache-2.0',
    extras_require={'test': ['pytest']},
)
