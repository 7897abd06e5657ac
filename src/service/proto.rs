//! Code generated from `proto/cogniplan/v1/planner.proto` (messages, tonic clients and servers)
//! and its encoded descriptor set for gRPC reflection.

#![allow(clippy::all, missing_docs)]

tonic::include_proto!("cogniplan.v1");

/// The encoded `FileDescriptorSet` of the API.
pub const FILE_DESCRIPTOR_SET: &[u8] =
    include_bytes!(concat!(env!("OUT_DIR"), "/cogniplan_descriptor.bin"));
