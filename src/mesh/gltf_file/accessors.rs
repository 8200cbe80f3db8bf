//! glTF accessors checked before the `gltf` crate reads them: the crate
//! trusts what it reads (an index accessor of floats reaches an
//! `unreachable!`, a stride shorter than an element an assertion, a count
//! of 0 an overflow), so every accessor a primitive reads is checked here
//! against the rules of the module documentation, and against the
//! declared lengths of its buffer view and buffer.

use crate::mesh::MeshError;
use gltf::accessor::{DataType, Dimensions};
use std::path::Path;

/// What a primitive reads an accessor for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Role {
    /// `POSITION`.
    Positions,
    /// `NORMAL`.
    Normals,
    /// `indices`.
    Indices,
}

impl Role {
    fn name(self) -> &'static str {
        match self {
            Role::Positions => "POSITION",
            Role::Normals => "NORMAL",
            Role::Indices => "indices",
        }
    }

    fn allows(self, dimensions: Dimensions, data: DataType) -> bool {
        match self {
            Role::Positions | Role::Normals => {
                dimensions == Dimensions::Vec3 && data == DataType::F32
            }
            Role::Indices => {
                dimensions == Dimensions::Scalar
                    && matches!(data, DataType::U8 | DataType::U16 | DataType::U32)
            }
        }
    }

    fn expected(self) -> &'static str {
        match self {
            Role::Positions | Role::Normals => "VEC3 FLOAT",
            Role::Indices => "SCALAR UNSIGNED_BYTE, UNSIGNED_SHORT or UNSIGNED_INT",
        }
    }
}

/// The specification's name of a component type.
fn component_name(data: DataType) -> &'static str {
    match data {
        DataType::I8 => "BYTE",
        DataType::U8 => "UNSIGNED_BYTE",
        DataType::I16 => "SHORT",
        DataType::U16 => "UNSIGNED_SHORT",
        DataType::U32 => "UNSIGNED_INT",
        DataType::F32 => "FLOAT",
    }
}

/// The specification's name of an accessor type.
fn type_name(dimensions: Dimensions) -> &'static str {
    match dimensions {
        Dimensions::Scalar => "SCALAR",
        Dimensions::Vec2 => "VEC2",
        Dimensions::Vec3 => "VEC3",
        Dimensions::Vec4 => "VEC4",
        Dimensions::Mat2 => "MAT2",
        Dimensions::Mat3 => "MAT3",
        Dimensions::Mat4 => "MAT4",
    }
}

/// The largest `byteStride` the specification allows.
const MAX_BYTE_STRIDE: u64 = 252;

/// Checks `accessor`, read as `role` by the primitive `at` (`mesh 0
/// primitive 1`) of the file `path`.
pub(crate) fn check(
    accessor: &gltf::Accessor<'_>,
    role: Role,
    at: &str,
    path: &Path,
) -> Result<(), MeshError> {
    let a = accessor.index();
    let (dimensions, data) = (accessor.dimensions(), accessor.data_type());
    let what = format!(
        "{at}: {} accessor {a} ({} {})",
        role.name(),
        type_name(dimensions),
        component_name(data)
    );
    let refuse = |why: String| MeshError::invalid(path, format!("{what}: {why}"));
    if !role.allows(dimensions, data) {
        return Err(MeshError::invalid(
            path,
            format!(
                "{at}: {} accessor {a} is {} {}, expected {}",
                role.name(),
                type_name(dimensions),
                component_name(data),
                role.expected()
            ),
        ));
    }
    if accessor.sparse().is_some() {
        return Err(refuse("sparse accessors are not supported".to_string()));
    }
    let count = accessor.count() as u64;
    if count == 0 {
        return Err(refuse("count 0 (the least is 1)".to_string()));
    }
    let Some(view) = accessor.view() else {
        return Err(refuse(
            "no bufferView (all zeros: nothing to draw)".to_string(),
        ));
    };
    let v = view.index();
    let component = data.size() as u64;
    let element = accessor.size() as u64;
    let stride = match view.stride() {
        Some(s) => {
            let s = s as u64;
            if s < element {
                return Err(refuse(format!(
                    "buffer view {v} has byteStride {s}, shorter than an element of {element} bytes"
                )));
            }
            if s % component != 0 {
                return Err(refuse(format!(
                    "buffer view {v} has byteStride {s}, not a multiple of the {component}-byte component"
                )));
            }
            if s > MAX_BYTE_STRIDE {
                return Err(refuse(format!(
                    "buffer view {v} has byteStride {s}, more than {MAX_BYTE_STRIDE}"
                )));
            }
            s
        }
        None => element,
    };
    // The last element starts `stride * (count - 1)` bytes after the first.
    let offset = accessor.offset() as u64;
    let end = (count - 1)
        .checked_mul(stride)
        .and_then(|x| x.checked_add(offset))
        .and_then(|x| x.checked_add(element));
    let view_length = view.length() as u64;
    match end {
        Some(end) if end <= view_length => {}
        _ => {
            return Err(refuse(format!(
                "{count} elements from byte {offset} (byteStride {stride}) do not fit in buffer view {v} of {view_length} bytes"
            )))
        }
    }
    let buffer = view.buffer();
    let view_offset = view.offset() as u64;
    let buffer_length = buffer.length() as u64;
    if view_offset
        .checked_add(view_length)
        .is_none_or(|end| end > buffer_length)
    {
        return Err(refuse(format!(
            "buffer view {v} (byteOffset {view_offset}, byteLength {view_length}) ends past the end of buffer {} ({buffer_length} bytes)",
            buffer.index()
        )));
    }
    Ok(())
}
