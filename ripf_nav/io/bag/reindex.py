"""
``ripf-nav bag reindex BAG``: repair the bag a crash leaves (footer-less MCAP, no metadata).

What is done
------------
1. The bag is scanned as :func:`ripf_nav.io.bag.info.bag_info` does (every record, front to back).
2. Each MCAP file without a footer, or with damage (truncated, corrupt, failed CRC), is rewritten
   from what the scan recovers: the same header (profile, library), schemas, channels with their
   metadata (``offered_qos_profiles``, ``topic_type_hash``), every recovered message with its log
   time, publish time and sequence, metadata and attachment records; then chunk and message
   indexes, statistics, summary and footer (``mcap.writer.Writer``, uncompressed 1 MiB chunks),
   plus the ``rosbag2`` metadata record (``serialized_metadata``) rosbag2 writes on close. The
   new file is written beside the old one (``*.mcap.reindex.tmp``), fsynced, checked with
   ``mcap.reader.make_reader`` (its statistics must count every recovered message), and only
   then swapped in: the damaged original is kept as ``<name>.mcap.orig``.
3. ``metadata.yaml`` (rosbag2 version 9, storage ``mcap``) is rebuilt when it is missing,
   unreadable, disagrees with the files, or a file was rewritten: per topic name, type, ``cdr``,
   offered QoS profiles and type hash from the channel metadata, and counts and times of the
   recovered messages; ``ros_distro`` and ``custom_data`` are kept from the old file where it
   parses (else ``$ROS_DISTRO``, else ``jazzy``). An old ``metadata.yaml`` is kept as
   ``metadata.yaml.orig``. It is written atomically (temporary file, fsync, rename).

Do not run it on a bag that is still being recorded. An intact bag is left alone
(``changed: false``). An existing backup is never overwritten: the
repair is refused (:class:`ripf_nav.io.bag.reader.BagReadError`, exit 2) until it is moved away.

JSON document (``--json``)::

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
from mcap.writer import CompressionType
from mcap.writer import Writer as McapWriter

from ripf_nav.io.bag.info import bag_info
from ripf_nav.io.bag.reader import BagReader, BagReadError
from ripf_nav.io.bag.writer import _dump_yaml, _fsync_directory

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
    metadata_damage = any(d['kind'] in ('missing_metadata', 'bad_metadata', 'missing_file',
                                        'metadata_mismatch') for d in report['damage'])
    rebuild_metadata = metadata_damage or bool(to_rewrite)

    yaml_path = bag / 'metadata.yaml'
    yaml_backup = bag / 'metadata.yaml.orig'
    for name in to_rewrite:                       # refuse before touching anything
        backup = bag / f'{name}.orig'
        if backup.exists():
            raise BagReadError(f'{backup}: a backup exists already; move it away to reindex')
    if rebuild_metadata and yaml_path.exists() and yaml_backup.exists():
        raise BagReadError(f'{yaml_backup}: a backup exists already; move it away to reindex')

    reader = BagReader(bag)
    old_info = reader.metadata or {}
    files = []
    for index, file_path in enumerate(reader.files):
        name = reader.relative(file_path)
        entry = next(f for f in report['files'] if f['path'] == name)
        row = {'path': name, 'action': 'kept', 'backup': None, 'messages': entry['messages']}
        if not entry['readable']:
            row['action'] = 'skipped'             # not MCAP; left out of metadata.yaml
        elif name in to_rewrite:
            bag_document = _metadata(report, old_info)['rosbag2_bagfile_information']
            _rewrite(reader, index, file_path, entry['messages'], bag_document)
            row.update(action='rewritten', backup=f'{name}.orig')
        files.append(row)

    backup_name = None
    if rebuild_metadata:
        if yaml_path.exists():
            os.replace(yaml_path, yaml_backup)
            backup_name = yaml_backup.name
        _write_atomically(yaml_path, _dump_yaml(_metadata(report, old_info)))
        _fsync_directory(bag)
    return {
        'bag': str(path),
        'changed': rebuild_metadata,
        'files': files,
        'metadata_yaml': 'rebuilt' if rebuild_metadata else 'kept',
        'metadata_backup': backup_name,
        'messages': report['messages'],
        'topics': [{'name': t['name'], 'type': t['type'], 'count': t['count']}
                   for t in report['topics']],
        'damage': report['damage'],
    }


def _rewrite(reader: BagReader, index: int, path: Path, expected: int,
             bag_document: dict) -> None:
    """Stream file ``index`` into a complete MCAP beside it, check it, then swap it in."""
    tmp = path.with_name(path.name + '.reindex.tmp')
    scan, records = reader.scan(index)
    schema_ids, channel_ids, written = {}, {}, 0
    with open(tmp, 'wb') as stream:
        writer = McapWriter(stream, chunk_size=1024 * 1024, compression=CompressionType.NONE)
        for record, _ in records:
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
        writer.add_metadata('rosbag2', {'serialized_metadata': _dump_yaml(bag_document)})
        writer.finish()
        stream.flush()
        os.fsync(stream.fileno())
    with open(tmp, 'rb') as stream:
        summary = make_reader(stream).get_summary()
    counted = summary.statistics.message_count if summary and summary.statistics else -1
    if written != expected or counted != expected:
        tmp.unlink()
        raise ReindexCheckError(f'{path.name}: rewritten file holds {counted} messages, '
                                f'{expected} were recovered; original left untouched')
    os.replace(path, path.with_name(path.name + '.orig'))
    os.replace(tmp, path)
    _fsync_directory(path.parent)


def _metadata(report: dict, old: dict) -> dict:
    """Return the rosbag2 version-9 ``metadata.yaml`` document for what :func:`bag_info` read."""
    def nanoseconds(value):
        return {'nanoseconds': int(value)}

    start = report['start_ns'] or 0
    duration = (report['end_ns'] - report['start_ns']) if report['start_ns'] is not None else 0
    files = []
    for entry in (f for f in report['files'] if f['readable']):
        first = entry['start_ns'] or 0
        span = (entry['end_ns'] - entry['start_ns']) if entry['start_ns'] is not None else 0
        files.append({'path': entry['path'],
                      'starting_time': {'nanoseconds_since_epoch': int(first)},
                      'duration': nanoseconds(span),
                      'message_count': entry['messages']})
    return {'rosbag2_bagfile_information': {
        'version': 9,
        'storage_identifier': 'mcap',
        'duration': nanoseconds(duration),
        'starting_time': {'nanoseconds_since_epoch': int(start)},
        'message_count': report['messages'],
        'topics_with_message_count': [
            {'topic_metadata': {
                'name': topic['name'],
                'type': topic['type'],
                'serialization_format': topic['serialization_format'],
                'offered_qos_profiles': topic['offered_qos'],
                'type_description_hash': topic['type_hash'],
            },
             'message_count': topic['count']}
            for topic in report['topics']],
        'compression_format': '',
        'compression_mode': '',
        'relative_file_paths': [entry['path'] for entry in report['files'] if entry['readable']],
        'files': files,
        'custom_data': old.get('custom_data'),
        'ros_distro': old.get('ros_distro') or os.environ.get('ROS_DISTRO') or 'jazzy',
    }}


def _write_atomically(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + '.tmp')
    with open(tmp, 'w', encoding='utf-8') as stream:
        stream.write(text)
        stream.flush()
        os.fsync(stream.fileno())
    os.replace(tmp, path)
