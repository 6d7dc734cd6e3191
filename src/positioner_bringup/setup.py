from glob import glob

from setuptools import find_packages, setup

package_name = 'positioner_bringup'

# Executables installed to
# lib/positioner_bringup/
# (run with `ros2 run positioner_bringup <exe>`).
# One 'exe = module:function' per line; add yours here.
CONSOLE_SCRIPTS = [
    'positioner = positioner_bringup.cli:main',
    'echo_node = positioner_bringup.echo_node:main',
    'smoke_talker = positioner_bringup.smoke_node:talker_main',
    'smoke_listener = positioner_bringup.smoke_node:listener_main',
    'recorder = positioner_bringup.recorder_node:main',
    'player = positioner_bringup.player_node:main',
    'loop = positioner_bringup.loop_node:main',
]

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
        ('share/' + package_name + '/launch', glob('launch/*.py')),
    ],
    install_requires=['setuptools'],
    zip_safe=False,
    maintainer='positioner team',
    maintainer_email='positioner@example.com',
    description='See package.xml.',
    license='Apache-2.0',
    entry_points={'console_scripts': CONSOLE_SCRIPTS},
)
