"""Install the flexarm_control ament_python package (flexarm_control and flexarm_plants)."""

from glob import glob

from setuptools import Extension, find_packages, setup

package_name = 'flexarm_control'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(include=['flexarm_control', 'flexarm_control.*',
                                    'flexarm_plants', 'flexarm_plants.*']),
    # The MuJoCo plant finds its shipped models next to its module, the nodes their Fast
    # DDS writer profile next to dds_profile.py.
    package_data={'flexarm_plants': ['models/*.xml'],
                  'flexarm_control.ros_interface': ['fastdds_profile.xml']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
        ('share/' + package_name + '/config/examples', glob('config/examples/*.yaml')),
        ('share/' + package_name + '/config/cluster',
         glob('config/cluster/*.yaml') + glob('config/cluster/*.py')),
        ('share/' + package_name + '/launch', glob('launch/*.launch.py')),
        ('share/' + package_name + '/models', glob('flexarm_plants/models/*.xml')),
    ],
    # The plants' compiled kernels, the chattering filter's recursion, the path error's
    # search and the laws' bound checks (flexarm_plants/kernels.py, evaluation/highpass.py,
    # evaluation/path_error.py and controllers/base.py fall back to the same functions in
    # Python, to scipy.signal's, to a k-d tree search and to Python loops where no C
    # compiler built them: optional).
    ext_modules=[Extension(name, [source], extra_compile_args=['-O2', '-ffp-contract=off'],
                           include_dirs=['flexarm_plants'],
                           depends=['flexarm_plants/_float64_buffer.h'], optional=True)
                 for name, source in (
                     ('flexarm_plants._kernels', 'flexarm_plants/_kernels.c'),
                     ('flexarm_control.evaluation._sosfilt',
                      'flexarm_control/evaluation/_sosfilt.c'),
                     ('flexarm_control.evaluation._nearest_segment',
                      'flexarm_control/evaluation/_nearest_segment.c'),
                     ('flexarm_control.controllers._bounds',
                      'flexarm_control/controllers/_bounds.c'))],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='flexarm developers',
    maintainer_email='flexarm@example.com',
    description='Decentralized joint control of flexible and coupled mechanisms.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'plant_simulator = flexarm_plants.nodes.plant_simulator:main',
            'joint_controller = flexarm_control.nodes.joint_controller:main',
            'trajectory_publisher = flexarm_control.nodes.trajectory_publisher:main',
            'bag_recorder = flexarm_control.nodes.bag_recorder:main',
            'evaluator = flexarm_control.nodes.evaluator:main',
            'bag_player = flexarm_control.nodes.bag_player:main',
            'node_container = flexarm_control.nodes.node_container:main',
            'command_mux = flexarm_control.nodes.command_mux:main',
            'trajectory_action = flexarm_control.nodes.trajectory_action:main',
            'flexarm = flexarm_control.cli:main',
        ],
    },
)
