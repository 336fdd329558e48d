from glob import glob

from setuptools import find_packages, setup

package_name = 'coopsearch_tools'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/launch', glob('launch/*.py')),
        (
            'share/' + package_name + '/config',
            glob('config/*.yaml') + glob('config/*.rviz') + glob('config/*.json'),
        ),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='coopsearch maintainers',
    maintainer_email='maintainers@coopsearch.org',
    description='coopsearch tools: launcher, in-process runner, recorder, replay, benchmarks, '
    'experiments.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'coopsearch = coopsearch_tools.cli:main',
            'recorder_node = coopsearch_tools.recorder_node:main',
            'replay = coopsearch_tools.replay:main',
        ],
    },
)
