"""
The reference bags hold the messages they were recorded with, byte for byte.

``bags/digests/<bag>.tsv.xz`` holds one line per message of ``bags/<bag>`` (topic, log time [ns],
SHA-256 of the serialized bytes), written by ``ripf-nav bag digest`` from the bags as recorded
(uncompressed chunks), before they were rewritten with zstd chunks. Each bag is read here by
two readers that share no code with ripf_nav or each other: mcap's seeking reader with chunk
CRCs checked, and rosbags' ``AnyReader``. Both must give the digest's messages, no old bag
needed.
"""

import hashlib
import lzma

from helpers import read_with_mcap, REPO
import pytest
from rosbags.highlevel import AnyReader

BAGS = sorted(p.parent for p in (REPO / 'bags').glob('*/metadata.yaml'))
DIGESTS = REPO / 'bags' / 'digests'


def digest_rows(bag):
    """``[(topic, log_time, sha256 hex)]`` from the bag's committed digest, header checked."""
    with lzma.open(DIGESTS / f'{bag.name}.tsv.xz', 'rt', encoding='utf-8') as stream:
        header, *lines = stream.read().splitlines()
    assert header == '# topic\tlog_time_ns\tsha256 of the serialized message'
    rows = []
    for line in lines:
        topic, log_time, sha = line.split('\t')
        rows.append((topic, int(log_time), sha))
    return rows


def test_every_reference_bag_has_a_digest_and_every_digest_a_bag():
    assert len(BAGS) >= 5
    assert sorted(p.name for p in DIGESTS.glob('*.tsv.xz')) == [f'{b.name}.tsv.xz' for b in BAGS]


@pytest.mark.parametrize('bag', BAGS, ids=lambda p: p.name)
def test_mcap_with_crc_checks_reads_the_digests_messages(bag):
    (mcap,) = bag.glob('*.mcap')
    summary, messages = read_with_mcap(mcap)
    read = [(topic, message.log_time, hashlib.sha256(message.data).hexdigest())
            for topic, message, _ in messages]
    statistics = summary.statistics
    expected = digest_rows(bag)
    assert len(expected) > 10_000
    assert statistics.message_count == len(read) == len(expected)
    assert sorted(read) == sorted(expected)


@pytest.mark.parametrize('bag', BAGS, ids=lambda p: p.name)
def test_rosbags_anyreader_reads_the_digests_messages(bag):
    with AnyReader([bag]) as reader:
        read = [(connection.topic, log_time, hashlib.sha256(raw).hexdigest())
                for connection, log_time, raw in reader.messages()]
    assert sorted(read) == sorted(digest_rows(bag))
