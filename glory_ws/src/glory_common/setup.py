from setuptools import find_packages, setup

package_name = 'glory_common'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={package_name: ['fastdds.xml']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='Glory developers',
    maintainer_email='dev@glory.invalid',
    description='Rotations, parameter tables and node glue shared by every Glory package.',
    license='Apache-2.0',
    extras_require={'test': ['pytest']},
)
