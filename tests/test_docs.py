"""The version says what changed: pyproject.toml is its one source, CHANGELOG.md has its section.

The Sphinx build itself is not run here (it executes every example, about 30 s);
CI runs the README's docs command after the tests.
"""
import json
import re
from importlib import metadata
from pathlib import Path

import pytest

import skfem_contact

ROOT = Path(__file__).resolve().parents[1]
DIST = "skfem-contact"
# PEP 440 as this project uses it: a release, then optionally a pre-release and a .devN
VERSION = re.compile(r"^(?P<release>\d+(?:\.\d+)*)(?P<pre>(?:a|b|rc)\d+)?(?:\.post\d+)?(?P<dev>\.dev\d+)?$")
SECTION = re.compile(r"^## \[(?P<version>[^\]]+)\] - (?P<when>\d{4}-\d{2}-\d{2}|Unreleased)\s*$", re.M)


def pyproject_version():
    project = re.search(r"^\[project\]$(.*?)^\[", (ROOT / "pyproject.toml").read_text(), re.M | re.S)
    return re.search(r'^version = "([^"]+)"$', project.group(1), re.M).group(1)


def changelog_sections():
    """``{release: "YYYY-MM-DD" or "Unreleased"}`` in file order, newest first."""
    return {m["version"]: m["when"] for m in SECTION.finditer((ROOT / "CHANGELOG.md").read_text())}


def test_version_is_the_installed_metadata():
    assert skfem_contact.__version__ == metadata.version(DIST)


@pytest.mark.parametrize("source", ["pyproject.toml", "__version__"])
def test_changelog_has_a_section_for_the_version(source):
    version = pyproject_version() if source == "pyproject.toml" else skfem_contact.__version__
    parts = VERSION.match(version)
    assert parts, f"{source} version {version!r} is not a release, pre-release or .devN"
    sections = changelog_sections()
    release = parts["release"]
    assert release in sections, f"CHANGELOG.md has no '## [{release}] - ...' section for {version}"
    # a version under way is marked Unreleased; a released one carries its date
    expected = "Unreleased" if parts["pre"] or parts["dev"] else "a date"
    assert (sections[release] == "Unreleased") == (expected == "Unreleased"), \
        f"CHANGELOG.md's {release} section says {sections[release]!r}; {version} needs {expected}"


def test_changelog_sections_run_newest_first():
    releases = [tuple(int(p) for p in VERSION.match(v)["release"].split(".")) for v in changelog_sections()]
    assert releases and releases == sorted(releases, reverse=True)
    assert list(changelog_sections().values())[1:].count("Unreleased") == 0   # only the newest is


def test_installed_metadata_is_this_trees_pyproject():
    """A stale install (pyproject bumped, package not reinstalled) would report an old version."""
    # the installed one, not the egg-info that pip's build leaves in the source tree
    # (first on sys.path under pytest, without a direct_url.json: the test skipped in CI)
    found = [d for d in metadata.distributions(name=DIST) if d.read_text("direct_url.json")]
    if not found:
        pytest.skip(f"{DIST} is not installed by pip")
    url = json.loads(found[0].read_text("direct_url.json")).get("url")
    if url != ROOT.as_uri():
        pytest.skip(f"{DIST} was installed from {url}, not from this tree ({ROOT})")
    assert metadata.version(DIST) == pyproject_version(), \
        f"installed {metadata.version(DIST)}, pyproject.toml says {pyproject_version()}: pip install again"
