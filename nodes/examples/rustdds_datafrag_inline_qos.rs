//! Reproducer for the RustDDS 0.15.1 DATA_FRAG inline-QoS bug, with RustDDS alone.
//!
//! RustDDS writes an `Option<ParameterList>` with speedy when it serialises a DATA_FRAG that has
//! inline QoS (`messages/submessages/data_frag.rs`, `write_value(&self.inline_qos)`): one stray
//! tag byte `01` before the parameter list, not counted in the submessage length. Every
//! fragmented sample whose write options give a related sample identity (every service reply
//! of ros2-client, which is how Fast DDS clients match replies to requests) is malformed.
//!
//! Two participants of one process, one reliable keep-all topic. Samples of three kinds are
//! written, each waited for up to 10 s:
//! - 100 kB without write options: fragmented (the loopback budget is about 65 kB), arrives;
//! - 1 kB with a related sample identity: inline QoS in an unfragmented DATA, arrives;
//! - 100 kB with a related sample identity: inline QoS in DATA_FRAGs, never arrives.
//!
//! `cargo run -p sprl-nodes --example rustdds_datafrag_inline_qos [DOMAIN]` (default 169);
//! exits 1 when the bug shows. On the wire (`tcpdump -i lo -w frag.pcap udp`), each DATA_FRAG
//! of the third sample has the InlineQos flag (0x02) and `01 83 00 18 00` right after
//! sampleSize: the stray `01`, then PID_RELATED_SAMPLE_IDENTITY (0x0083) with length 24.

use std::time::{Duration, Instant};

use ros2_client::dds::rustdds::{
    self, DataWriterStatus, DomainParticipantBuilder, QosPolicyBuilder, RTPSEntity, SampleIdentity,
    SequenceNumber, StatusEvented, TopicKind, WriteOptionsBuilder,
    policy::{History, Reliability},
};
use serde::{Deserialize, Serialize};

#[derive(Serialize, Deserialize, Clone, Debug)]
struct Blob {
    tag: u32,
    bytes: Vec<u8>,
}

fn main() {
    let domain: u16 = std::env::args()
        .nth(1)
        .map(|d| d.parse().expect("DOMAIN is a number"))
        .unwrap_or(169);
    let qos = QosPolicyBuilder::new()
        .reliability(Reliability::Reliable {
            max_blocking_time: rustdds::Duration::from_secs(1),
        })
        .history(History::KeepAll)
        .build();
    let writer_dp = DomainParticipantBuilder::new(domain)
        .build()
        .expect("writer participant");
    let reader_dp = DomainParticipantBuilder::new(domain)
        .build()
        .expect("reader participant");
    let topic_of = |dp: &rustdds::DomainParticipant| {
        dp.create_topic(
            "datafrag_inline_qos".to_string(),
            "Blob".to_string(),
            &qos,
            TopicKind::NoKey,
        )
        .expect("topic")
    };
    let writer = writer_dp
        .create_publisher(&qos)
        .expect("publisher")
        .create_datawriter_no_key_cdr::<Blob>(&topic_of(&writer_dp), None)
        .expect("writer");
    let mut reader = reader_dp
        .create_subscriber(&qos)
        .expect("subscriber")
        .create_datareader_no_key_cdr::<Blob>(&topic_of(&reader_dp), None)
        .expect("reader");

    let start = Instant::now();
    let mut matched = false;
    while !matched {
        while let Some(status) = writer.try_recv_status() {
            matched |= matches!(status, DataWriterStatus::PublicationMatched { .. });
        }
        assert!(
            start.elapsed() < Duration::from_secs(20),
            "the reader never matched"
        );
        std::thread::sleep(Duration::from_millis(20));
    }

    // Any identity will do: the reader only has to carry it back.
    let identity = SampleIdentity {
        writer_guid: reader.guid(),
        sequence_number: SequenceNumber::new(7),
    };
    let cases = [
        (1, 100_000, false, "100 kB, no inline QoS (DATA_FRAG)"),
        (2, 1_000, true, "1 kB, related sample identity (DATA)"),
        (
            3,
            100_000,
            true,
            "100 kB, related sample identity (DATA_FRAG)",
        ),
    ];
    let mut lost = 0;
    for (tag, size, with_identity, what) in cases {
        let blob = Blob {
            tag,
            bytes: vec![0xab; size],
        };
        let options = if with_identity {
            WriteOptionsBuilder::new()
                .related_sample_identity(identity)
                .build()
        } else {
            WriteOptionsBuilder::new().build()
        };
        writer
            .write_with_options(blob, options)
            .map_err(|e| format!("{e:?}"))
            .expect("write");
        let start = Instant::now();
        let arrived = loop {
            match reader.take_next_sample() {
                Ok(Some(s)) if s.value().tag == tag => break true,
                Ok(_) => {}
                Err(e) => panic!("read: {e:?}"),
            }
            if start.elapsed() > Duration::from_secs(10) {
                break false;
            }
            std::thread::sleep(Duration::from_millis(10));
        };
        println!(
            "{what}: {}",
            if arrived {
                "arrived"
            } else {
                "NOT received within 10 s"
            }
        );
        lost += usize::from(!arrived);
    }
    if lost > 0 {
        std::process::exit(1);
    }
}
