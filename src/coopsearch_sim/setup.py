from glob import glob

from setuptools import find_packages, setup

package_name = 'coopsearch_sim'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/launch', glob('launch/*.py')),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='coopsearch maintainers',
    maintainer_email='maintainers@coopsearch.org',
    description='coopsearch simulator: ground truth, sensors, kinematics and the communication '
    'channel.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'sim_node = coopsearch_sim.sim_node:main',
            'coverage_sim_node = coopsearch_sim.coverage_sim_node:main',
            'hex_sim_node = coopsearch_sim.hex_sim_node:main',
            'vorsearch_sim_node = coopsearch_sim.vorsearch_sim_node:main',
        ],
    },
)
