"""Repack dm_control's wheel without what ``dm_control.suite`` never reads, so the device kit fits its limit.

    python benchmarks/device/slim_wheel.py dm_control-1.0.28-py3-none-any.whl OUT_DIR

dm_control 1.0.28's wheel is 56 MB, 49 MB of it assets the suite does not load: ``locomotion/`` (the
CMU humanoid, mazes and soccer, 85 MB unpacked), the dog's meshes and textures (``suite/dog_assets``, 21 MB;
only the four dog tasks read them), the reference frames of dm_control's own tests, the Blender add-on and
the ``*_test.py`` modules. The rest (the suite with every other domain's XML, ``mujoco``, ``rl``, ``utils``,
``_render``, and ``composer``/``mjcf``/``entities``/``manipulation`` with their third-party assets) is kept
as it is, so every suite task but the dog's still loads. The slim wheel's version gets the local label
``+slim`` (``1.0.28+slim``), so a run directory's ``run_info.json`` says which dm_control it rendered with.
"""

import base64
import hashlib
import re
import sys
import zipfile
from pathlib import Path

DROPPED = (
    re.compile(r"^dm_control/locomotion/"),
    re.compile(r"^dm_control/suite/dog_assets/"),
    re.compile(r"^dm_control/mujoco/testing/"),
    re.compile(r"^dm_control/blender/"),
    re.compile(r"_test\.py$"),
)
LABEL = "slim"


def _record_hash(data):
    digest = base64.urlsafe_b64encode(hashlib.sha256(data).digest()).rstrip(b"=").decode()
    return f"sha256={digest},{len(data)}"


def slim_wheel(wheel, out_dir):
    """Write the slim wheel into ``out_dir`` and return its path. RECORD is written anew, hashes included,
    so pip installs it as it would the original."""
    wheel = Path(wheel)
    name, version, *tags = wheel.stem.split("-")
    new_version = f"{version}+{LABEL}"
    old_info, new_info = f"{name}-{version}.dist-info", f"{name}-{new_version}.dist-info"
    out = Path(out_dir) / ("-".join([name, new_version, *tags]) + ".whl")
    records = []
    with zipfile.ZipFile(wheel) as source, zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as target:
        for item in source.infolist():
            path = item.filename
            if any(pattern.search(path) for pattern in DROPPED) or path == f"{old_info}/RECORD":
                continue
            data = source.read(item)
            if path.startswith(f"{old_info}/"):
                path = new_info + path[len(old_info):]
                if path.endswith("/METADATA"):
                    data = re.sub(rb"^Version: .*$", f"Version: {new_version}".encode(), data, count=1,
                                  flags=re.MULTILINE)
            target.writestr(path, data)
            records.append(f"{path},{_record_hash(data)}")
        records.append(f"{new_info}/RECORD,,")
        target.writestr(f"{new_info}/RECORD", "\n".join(records) + "\n")
    return out


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(__doc__.strip().splitlines()[2].strip())
    print(slim_wheel(sys.argv[1], sys.argv[2]))
