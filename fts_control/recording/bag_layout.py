"""Where the files of a recording are: one bare ``.mcap`` file, or a rosbag2 bag folder.

A split recording is a folder laid out as rosbag2 (Jazzy) lays out a bag
(``rosbag2_cpp/src/rosbag2_cpp/writers/sequential_writer.cpp``, ``format_storage_uri``): the
folder ``NAME/`` holds ``NAME_0.mcap``, ``NAME_1.mcap``, ... and one ``metadata.yaml``, whose
``relative_file_paths`` lists the files in order. Readers take the folder, its
``metadata.yaml``, or any single ``.mcap`` file.
"""

from __future__ import annotations

import os
from pathlib import Path

import yaml

from fts_control.recording.errors import LogError, TruncatedLogError
from fts_control.recording.rosbag2_metadata import METADATA_FILE_KEY, BagMetadata

METADATA_FILE = "metadata.yaml"
FILE_EXTENSION = ".mcap"


def split_file_path(folder: Path, index: int) -> Path:
    """The ``index``-th file of the bag ``folder``: ``folder/<folder name>_<index>.mcap``."""
    return folder / f"{folder.name}_{index}{FILE_EXTENSION}"


def write_metadata_file(folder: Path, bag: BagMetadata) -> None:
    """Write ``folder/metadata.yaml`` of ``bag``, replacing the old one in one step (a reader
    never sees it half written)."""
    target = folder / METADATA_FILE
    partial = folder / f".{METADATA_FILE}.partial"
    partial.write_text(bag.to_metadata_file())
    os.replace(partial, target)


def files_on_disk(folder: Path) -> list[Path]:
    """The split files present in ``folder``, by index from 0 up to the first one missing
    (``metadata.yaml`` lists only the closed ones; a killed recorder leaves one more)."""
    files = []
    while (path := split_file_path(folder, len(files))).exists():
        files.append(path)
    return files


def recording_files(path: str | Path) -> list[Path]:
    """The MCAP files of the recording at ``path``, in order.

    Raises:
        LogError: a bag folder's ``metadata.yaml`` cannot be read or lists no file.
        TruncatedLogError: a bag folder without ``metadata.yaml`` (its recorder was killed
            before its first file was complete).
    """
    path = Path(path)
    if path.is_dir():
        folder, metadata_file = path, path / METADATA_FILE
    elif path.name == METADATA_FILE:
        folder, metadata_file = path.parent, path
    else:
        return [path]
    if not metadata_file.exists():
        present = sorted(file.name for file in folder.glob(f"*{FILE_EXTENSION}"))
        raise TruncatedLogError(
            f"{folder} has no {METADATA_FILE}: its recorder stopped before closing a file; its "
            f"files {present} can be read one by one, a cut-off one after "
            f"`fts-control recover FILE.mcap FIXED.mcap`."
        )
    try:
        bag = yaml.safe_load(metadata_file.read_text())[METADATA_FILE_KEY]
        names = [str(name) for name in bag["relative_file_paths"]]
    except (OSError, yaml.YAMLError, KeyError, TypeError) as err:
        raise LogError(f"{metadata_file} is not a rosbag2 metadata file ({err}).") from None
    if not names:
        raise LogError(f"{metadata_file} lists no file in relative_file_paths.")
    return [folder / name for name in names]
