//! A sample as its CDR bytes, and the rustdds adapters that send and receive it so.

use ros2_client::dds::rustdds;

/// A serialized sample as rosbag2 stores it: the 4-byte CDR encapsulation header (`00 01 00 00`
/// little-endian, `00 00 00 00` big-endian) followed by the CDR body.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RawSample(pub Vec<u8>);

/// The byte order a CDR sample's encapsulation header announces.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CdrByteOrder {
    /// `00 01`: CDR little-endian.
    Little,
    /// `00 00`: CDR big-endian.
    Big,
}

impl CdrByteOrder {
    /// The byte order of `sample` (header included), if its first two bytes are plain CDR.
    pub fn of(sample: &[u8]) -> Option<CdrByteOrder> {
        match sample.get(..2) {
            Some([0x00, 0x01]) => Some(CdrByteOrder::Little),
            Some([0x00, 0x00]) => Some(CdrByteOrder::Big),
            _ => None,
        }
    }
}

/// The rustdds serializer adapter of raw little-endian samples: the body is sent as it is and
/// rustdds writes the encapsulation header (with zero options, as RTPS 2.3 asks of senders).
#[derive(Debug)]
pub struct RawLittleEndian;

/// Like [`RawLittleEndian`], for big-endian samples.
#[derive(Debug)]
pub struct RawBigEndian;

fn raw_body(sample: &RawSample) -> rustdds::bytes::Bytes {
    rustdds::bytes::Bytes::copy_from_slice(sample.0.get(4..).unwrap_or_default())
}

impl rustdds::no_key::SerializerAdapter<RawSample> for RawLittleEndian {
    type Error = std::convert::Infallible;

    fn output_encoding() -> rustdds::RepresentationIdentifier {
        rustdds::RepresentationIdentifier::CDR_LE
    }

    fn to_bytes(value: &RawSample) -> Result<rustdds::bytes::Bytes, Self::Error> {
        Ok(raw_body(value))
    }
}

impl rustdds::no_key::SerializerAdapter<RawSample> for RawBigEndian {
    type Error = std::convert::Infallible;

    fn output_encoding() -> rustdds::RepresentationIdentifier {
        rustdds::RepresentationIdentifier::CDR_BE
    }

    fn to_bytes(value: &RawSample) -> Result<rustdds::bytes::Bytes, Self::Error> {
        Ok(raw_body(value))
    }
}

/// The rustdds deserializer adapter that keeps a received sample as its bytes: the
/// representation identifier the sample arrived with, two zero option bytes, the body.
#[derive(Debug)]
pub struct RawAdapter;

/// [`RawAdapter`]'s decoder.
#[derive(Debug, Clone, Copy)]
pub struct RawDecoder;

const RAW_ENCODINGS: [rustdds::RepresentationIdentifier; 2] = [
    rustdds::RepresentationIdentifier::CDR_LE,
    rustdds::RepresentationIdentifier::CDR_BE,
];

impl rustdds::no_key::DeserializerAdapter<RawSample> for RawAdapter {
    type Error = std::convert::Infallible;
    type Decoded = RawSample;

    fn supported_encodings() -> &'static [rustdds::RepresentationIdentifier] {
        &RAW_ENCODINGS
    }

    fn transform_decoded(decoded: RawSample) -> RawSample {
        decoded
    }
}

impl<'de> rustdds::no_key::Decode<'de, RawSample> for RawDecoder {
    type Error = std::convert::Infallible;

    fn decode_bytes(
        self,
        input_bytes: &'de [u8],
        encoding: rustdds::RepresentationIdentifier,
    ) -> Result<RawSample, Self::Error> {
        let mut data = Vec::with_capacity(input_bytes.len() + 4);
        data.extend_from_slice(&encoding.to_bytes());
        data.extend_from_slice(&[0, 0]);
        data.extend_from_slice(input_bytes);
        Ok(RawSample(data))
    }
}

impl rustdds::no_key::DefaultDecoder<RawSample> for RawAdapter {
    type Decoder = RawDecoder;
    const DECODER: RawDecoder = RawDecoder;
}
