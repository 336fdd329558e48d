from glob import glob

from setuptools import find_packages, setup

package_name = 'coopsearch_agent'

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
    description='coopsearch search agent: probability maps, cooperative planning, the agent node.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'agent_node = coopsearch_agent.agent_node:main',
            'service_node = coopsearch_agent.service_node:main',
            'wmr_node = coopsearch_agent.wmr_node:main',
            'hex_agent_node = coopsearch_agent.hex_agent_node:main',
            'vorsearch_agent_node = coopsearch_agent.vorsearch_agent_node:main',
        ],
    },
)
