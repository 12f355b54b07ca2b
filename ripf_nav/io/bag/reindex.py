"""
``ripf-nav bag reindex BAG`` and ``bag rewrite BAG OUT``: MCAP files written anew by mcap.

A file is copied record by record from what :meth:`BagReader.scan` recovers (header, schemas,
channels with their metadata, every message with its log time, publish time and sequence,
metadata and attachments), through ``mcap.writer.Writer`` (zstd chunks, indexes,
statistics, summary, footer) with the ``rosbag2`` metadata record rosbag2 writes on close;
fsynced, then read back with ``make_reader`` (its statistics must count every recovered message).

*reindex* repairs a bag in place: each file without a footer or with damage is rewritten beside
itself (``*.mcap.reindex.tmp``) and swapped in, the original kept as ``<name>.mcap.orig``;
``metadata.yaml`` is rebuilt (the old one kept as ``metadata.yaml.orig``) when it is missing,
unreadable, disagrees with the files, or a file was rewritten. ``ros_distro`` and
``custom_data`` are kept where the old one parses. An intact bag is left alone; an existing
backup is never overwritten (:class:`BagReadError`, exit 2). Not for a bag being recorded.

*rewrite* copies every file of a bag, intact or not, into a new bag directory with a rebuilt
``metadata.yaml``: how the reference bags got zstd chunks, their messages unchanged.

JSON document of reindex (``--json``)::

    {"bag": str, "changed": bool,
     "files": [{"path": str, "action": "rewritten" | "kept" | "skipped", "backup": str | null,
                "messages": int}],
     "metadata_yaml": "rebuilt" | "kept", "metadata_backup": str | null,
     "messages": int, "topics": [{"name": str, "type": str, "count": int}],
     "damage": [{"kind", "file", "detail"}]}        # as found before the repair
"""

from __future__ import annotations

import os
from pathlib import Path

from mcap.reader import make_reader
from mcap.records import Attachment, Channel, Header, Message, Metadata, Schema
from mcap.writer import Writer as McapWriter

from ripf_nav.io.bag.info import bag_info
from ripf_nav.io.bag.reader import BagReader, BagReadError
from ripf_nav.io.bag.writer import (_fsync_directory, bag_metadata, BagExistsError, dump_yaml,
                                    write_atomically)

#: Damage that makes a file worth rewriting (anything else concerns metadata.yaml only).
FILE_DAMAGE = frozenset({'missing_footer', 'truncated', 'corrupt', 'crc_mismatch',
                         'unknown_channel'})


class ReindexCheckError(RuntimeError):
    """A rewritten file did not read back with every recovered message (nothing was swapped)."""


def reindex(path: str | Path) -> dict:
    """
    Repair bag directory ``path`` in place (see the module docstring).

    Parameters
    ----------
    path : str or Path
        Bag directory.

    Returns
    -------
    dict
        The report of the module docstring.

    Raises
    ------
    BagReadError
        Not a bag directory, nothing readable, or a backup exists already.
    ReindexCheckError
        A rewritten file failed its read-back check (the original is untouched).

    """
    bag = Path(path)
    if bag.is_file() or not bag.exists():
        raise BagReadError(f'{bag}: reindex needs a bag directory (the one holding the .mcap)'
                           if bag.is_file() else f'{bag}: no such bag directory')
    report = bag_info(bag)
    damaged = {d['file'] for d in report['damage'] if d['kind'] in FILE_DAMAGE}
    to_rewrite = [f['path'] for f in report['files']
                  if f['readable'] and (f['path'] in damaged or not f['footer'])]
    rebuild_metadata = bool(to_rewrite) or any(
        d['kind'] in ('missing_metadata', 'bad_metadata', 'missing_file', 'metadata_mismatch')
        for d in report['damage'])
    yaml_path, yaml_backup = bag / 'metadata.yaml', bag / 'metadata.yaml.orig'
    backups = [bag / f'{name}.orig' for name in to_rewrite]
    if rebuild_metadata and yaml_path.exists():
        backups.append(yaml_backup)
    for backup in backups:                        # refuse before touching anything
        if backup.exists():
            raise BagReadError(f'{backup}: a backup exists already; move it away to reindex')

    reader = BagReader(bag)
    document = _metadata(report, reader.metadata or {})
    files = []
    for index, file_path in enumerate(reader.files):
        entry = report['files'][index]
        row = {'path': entry['path'], 'action': 'kept', 'backup': None,
               'messages': entry['messages']}
        if not entry['readable']:
            row['action'] = 'skipped'             # not MCAP; left out of metadata.yaml
        elif entry['path'] in to_rewrite:
            tmp = file_path.with_name(file_path.name + '.reindex.tmp')
            _copy(reader, index, tmp, entry['messages'], document)
            os.replace(file_path, file_path.with_name(file_path.name + '.orig'))
            os.replace(tmp, file_path)
            _fsync_directory(bag)
            row.update(action='rewritten', backup=f"{entry['path']}.orig")
        files.append(row)
    backup_name = None
    if rebuild_metadata:
        if yaml_path.exists():
            os.replace(yaml_path, yaml_backup)
            backup_name = yaml_backup.name
        write_atomically(yaml_path, dump_yaml(document))
    return {
        'bag': str(path), 'changed': rebuild_metadata, 'files': files,
        'metadata_yaml': 'rebuilt' if rebuild_metadata else 'kept',
        'metadata_backup': backup_name,
        'messages': report['messages'],
        'topics': [{'name': t['name'], 'type': t['type'], 'count': t['count']}
                   for t in report['topics']],
        'damage': report['damage'],
    }


def rewrite(path: str | Path, out: str | Path, chunk_size: int = 1 << 20) -> dict:
    """
    Copy bag ``path`` into the new directory ``out`` in zstd chunks of ``chunk_size`` bytes.

    Returns ``{bag, out, messages, files: [{path, messages}], damage}`` (damage as found in
    ``path``); raises :class:`BagReadError` (nothing readable), :class:`BagExistsError` (``out``
    exists) or :class:`ReindexCheckError` (a written file failed its read-back check).
    """
    report = bag_info(path)
    reader = BagReader(path)
    out = Path(out)
    try:
        out.mkdir(parents=True)
    except FileExistsError:
        raise BagExistsError(f'{str(out)!r} exists already; refusing to overwrite it') from None
    document = _metadata(report, reader.metadata or {})
    files = [(index, f) for index, f in enumerate(report['files']) if f['readable']]
    for index, entry in files:
        _copy(reader, index, out / entry['path'], entry['messages'], document, chunk_size)
    write_atomically(out / 'metadata.yaml', dump_yaml(document))
    return {'bag': str(path), 'out': str(out), 'messages': report['messages'],
            'files': [{'path': f['path'], 'messages': f['messages']} for _, f in files],
            'damage': report['damage']}


def _copy(reader: BagReader, index: int, target: Path, expected: int, document: dict,
          chunk_size: int = 1 << 20) -> None:
    """Write what the scan of file ``index`` recovers to ``target``; check it reads back."""
    schema_ids, channel_ids, written = {}, {}, 0
    with open(target, 'wb') as stream:
        writer = McapWriter(stream, chunk_size=chunk_size)   # zstd, CRCs, every index
        for record, _ in reader.scan(index)[1]:
            if isinstance(record, Header):
                writer.start(profile=record.profile, library=record.library)
            elif isinstance(record, Schema):
                schema_ids[record.id] = writer.register_schema(
                    name=record.name, encoding=record.encoding, data=record.data)
            elif isinstance(record, Channel):
                channel_ids[record.id] = writer.register_channel(
                    topic=record.topic, message_encoding=record.message_encoding,
                    schema_id=schema_ids.get(record.schema_id, 0),
                    metadata=dict(record.metadata))
            elif isinstance(record, Message):
                writer.add_message(channel_id=channel_ids[record.channel_id],
                                   log_time=record.log_time, data=record.data,
                                   publish_time=record.publish_time, sequence=record.sequence)
                written += 1
            elif isinstance(record, Metadata) and record.name != 'rosbag2':
                writer.add_metadata(record.name, dict(record.metadata))
            elif isinstance(record, Attachment):
                writer.add_attachment(record.create_time, record.log_time, record.name,
                                      record.media_type, record.data)
        writer.add_metadata('rosbag2', {'serialized_metadata': dump_yaml(
            document['rosbag2_bagfile_information'])})
        writer.finish()
        stream.flush()
        os.fsync(stream.fileno())
    with open(target, 'rb') as stream:
        summary = make_reader(stream, validate_crcs=True).get_summary()
    counted = summary.statistics.message_count if summary and summary.statistics else -1
    if written != expected or counted != expected:
        target.unlink()
        raise ReindexCheckError(f'{target.name}: written file holds {counted} messages, '
                                f'{expected} were recovered; original left untouched')


def _metadata(report: dict, old: dict) -> dict:
    """Return the ``metadata.yaml`` document of what :func:`bag_info` read."""
    return bag_metadata(report['topics'], [f for f in report['files'] if f['readable']],
                        old.get('ros_distro') or os.environ.get('ROS_DISTRO') or 'jazzy',
                        old.get('custom_data'))
