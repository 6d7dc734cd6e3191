from setuptools import find_packages, setup

package_name = 'positioner_control'

# Executables installed to
# lib/positioner_control/
# (run with `ros2 run positioner_control <exe>`).
# One 'exe = module:function' per line; add yours here.
CONSOLE_SCRIPTS = [
    # 'my_node = positioner_control.my_node:main',
    'controller = positioner_control.controller_node:main',
    'trajectory = positioner_control.trajectory_node:main',
    'pose_estimator = positioner_control.pose_estimator_node:main',
]

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=False,
    maintainer='positioner team',
    maintainer_email='positioner@example.com',
    description='See package.xml.',
    license='Apache-2.0',
    entry_points={'console_scripts': CONSOLE_SCRIPTS},
)
