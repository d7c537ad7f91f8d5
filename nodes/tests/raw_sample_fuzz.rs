//! Property tests of the raw CDR adapters (`sprl_nodes::transport`): what the DDS layer makes
//! of any bytes a writer sends. The decoder keeps every received body as it came, behind the
//! header of the representation it arrived with; the byte order is read from any prefix
//! without panicking; the encoders send the body of any sample, even one shorter than a
//! header; and the recorder's CDR decoding of such a sample is an error, not a panic.
//! `PROPTEST_CASES` sets the cases per property (README, "Fuzzing").

#[path = "../../tests/fuzz_support/mod.rs"]
mod fuzz_support;

use fuzz_support::check;
use proptest::prelude::*;
use ros2_client::dds::rustdds::RepresentationIdentifier;
use ros2_client::dds::rustdds::no_key::{Decode, SerializerAdapter};
use sprl_nodes::transport::{CdrByteOrder, RawBigEndian, RawDecoder, RawLittleEndian, RawSample};

const CASES: u32 = 300;

#[test]
fn any_received_bytes_are_kept_as_they_came() {
    let input = (
        proptest::collection::vec(any::<u8>(), 0..300),
        prop::sample::select(vec![
            RepresentationIdentifier::CDR_LE,
            RepresentationIdentifier::CDR_BE,
        ]),
    );
    check("raw decoder: any body", CASES, input, |(body, encoding)| {
        let sample = RawDecoder.decode_bytes(&body, encoding).unwrap();
        prop_assert_eq!(&sample.0[..2], &encoding.to_bytes()[..]);
        prop_assert_eq!(&sample.0[2..4], &[0u8, 0][..]);
        prop_assert_eq!(&sample.0[4..], &body[..]);
        let order = CdrByteOrder::of(&sample.0);
        prop_assert_eq!(
            order,
            Some(if encoding == RepresentationIdentifier::CDR_LE {
                CdrByteOrder::Little
            } else {
                CdrByteOrder::Big
            })
        );
        // The recorder decodes what it records: any body is a message or an error.
        let decoded = sprl_msgs::decode::<sprl_msgs::msg::EpisodeResultBatch>(&sample.0);
        Ok(if decoded.is_ok() {
            "decodes"
        } else {
            "rejected"
        }
        .into())
    });
}

#[test]
fn any_sample_is_sent_without_a_panic() {
    check(
        "raw encoders: any sample",
        CASES,
        (
            prop::sample::select(vec![vec![], vec![0u8, 1], vec![0, 0], vec![0, 1, 0, 0]]),
            proptest::collection::vec(any::<u8>(), 0..64),
        )
            .prop_map(|(head, tail)| [head, tail].concat()),
        |bytes| {
            let order = CdrByteOrder::of(&bytes);
            let sample = RawSample(bytes.clone());
            let little = RawLittleEndian::to_bytes(&sample).unwrap();
            let big = RawBigEndian::to_bytes(&sample).unwrap();
            let body = bytes.get(4..).unwrap_or_default();
            prop_assert_eq!(&little[..], body);
            prop_assert_eq!(&big[..], body);
            Ok(match order {
                Some(CdrByteOrder::Little) => "little",
                Some(CdrByteOrder::Big) => "big",
                None => "no CDR header",
            }
            .into())
        },
    );
}
