//! The gRPC codec: prost's, except that a message that does not decode is the client's fault
//! and answers `INVALID_ARGUMENT` (tonic's default says `INTERNAL`).

use tonic::Status;
use tonic::codec::{Codec, DecodeBuf, Decoder};
use tonic_prost::ProstCodec;

/// Prost encoding with client-side decode errors.
#[derive(Debug, Clone, Default)]
pub struct Proto<T, U>(ProstCodec<T, U>);

impl<T, U> Codec for Proto<T, U>
where
    T: prost::Message + Send + 'static,
    U: prost::Message + Default + Send + 'static,
{
    type Encode = T;
    type Decode = U;
    type Encoder = <ProstCodec<T, U> as Codec>::Encoder;
    type Decoder = InvalidOnError<<ProstCodec<T, U> as Codec>::Decoder>;

    fn encoder(&mut self) -> Self::Encoder {
        self.0.encoder()
    }

    fn decoder(&mut self) -> Self::Decoder {
        InvalidOnError(self.0.decoder())
    }
}

/// A decoder whose errors become `INVALID_ARGUMENT`.
#[derive(Debug)]
pub struct InvalidOnError<D>(D);

impl<D: Decoder<Error = Status>> Decoder for InvalidOnError<D> {
    type Item = D::Item;
    type Error = Status;

    fn decode(&mut self, buf: &mut DecodeBuf<'_>) -> Result<Option<Self::Item>, Status> {
        self.0.decode(buf).map_err(|e| {
            Status::invalid_argument(format!(
                "the request is not a valid protobuf message: {}",
                e.message()
            ))
        })
    }

    fn buffer_settings(&self) -> tonic::codec::BufferSettings {
        self.0.buffer_settings()
    }
}
