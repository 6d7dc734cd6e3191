from glob import glob

from setuptools import find_packages, setup

package_name = 'positioner_campaign'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/examples', glob('examples/*.yaml')),
    ],
    install_requires=['setuptools'],
    zip_safe=False,
    maintainer='positioner team',
    maintainer_email='positioner@example.com',
    description='See package.xml.',
    license='Apache-2.0',
    entry_points={'console_scripts': []},
)
