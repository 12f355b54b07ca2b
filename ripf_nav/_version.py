"""
Read the package version from the installed distribution metadata.

package.xml holds the one version string; setup.py copies it into the metadata read here.
"""

from importlib import metadata

try:
    __version__ = metadata.version('ripf_nav')
except metadata.PackageNotFoundError:  # running from a source tree that was never installed
    __version__ = '0+unknown'
