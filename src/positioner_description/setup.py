from glob import glob

from setuptools import find_packages, setup

package_name = 'positioner_description'

# Executables installed to
# lib/positioner_description/
# (run with `ros2 run positioner_description <exe>`).
# One 'exe = module:function' per line; add yours here.
CONSOLE_SCRIPTS = [
    # 'my_node = positioner_description.my_node:main',
]

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    package_data={package_name: ['data/*.yaml']},
    include_package_data=True,
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/data', glob('positioner_description/data/*.yaml')),
    ],
    install_requires=['setuptools'],
    zip_safe=False,
    maintainer='positioner team',
    maintainer_email='positioner@example.com',
    description='See package.xml.',
    license='Apache-2.0',
    entry_points={'console_scripts': CONSOLE_SCRIPTS},
)
