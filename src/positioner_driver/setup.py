from setuptools import find_packages, setup

package_name = 'positioner_driver'

# Executables installed to
# lib/positioner_driver/
# (run with `ros2 run positioner_driver <exe>`).
# One 'exe = module:function' per line; add yours here.
CONSOLE_SCRIPTS = [
    # 'my_node = positioner_driver.my_node:main',
    'driver = positioner_driver.driver_node:main',
]

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        (
            'share/' + package_name + '/config',
            ['config/calibration_sim.yaml', 'config/calibration_lab_example.yaml'],
        ),
    ],
    install_requires=['setuptools'],
    zip_safe=False,
    maintainer='positioner team',
    maintainer_email='positioner@example.com',
    description='See package.xml.',
    license='Apache-2.0',
    entry_points={'console_scripts': CONSOLE_SCRIPTS},
)
