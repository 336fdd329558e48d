"""Point the ROS message wheels' exported CMake files at this machine's include folders.

The Jazzy message wheels were built on a machine whose Python and numpy headers
lived under /opt/python/cp311-cp311; their ``*rosidl_generator_pyExport.cmake``
files name those folders, and CMake refuses imported targets with non-existent
include paths.  This rewrites them to the local ones.  Idempotent.
"""

import pathlib
import re
import sys
import sysconfig

import numpy


def main() -> int:
    prefix = pathlib.Path(sys.prefix)
    py_include = sysconfig.get_paths()['include']
    np_include = numpy.get_include()
    pattern = re.compile(r'/opt/python/cp\d+-cp\d+/include/python3\.\d+')
    np_pattern = re.compile(
        r'/opt/python/cp\d+-cp\d+/lib/python3\.\d+/site-packages/numpy/_core/include'
    )
    changed = 0
    for path in sorted(prefix.glob('share/*/cmake/*rosidl_generator_pyExport.cmake')):
        text = path.read_text()
        new = np_pattern.sub(np_include, text)
        new = pattern.sub(py_include, new)
        if new != text:
            path.write_text(new)
            changed += 1
    print(f'fix_wheel_cmake: {changed} file(s) rewritten under {prefix}/share')
    return 0


if __name__ == '__main__':
    sys.exit(main())
