//! Reflection of a compute shader's interface from its SPIR-V words, as niagara's
//! `parseShader` does: the descriptor bindings (set, binding, type, count), the workgroup
//! size with the specialization constants that set it, the push-constant block's size and
//! every specialization constant's id, type and default.
//!
//! Only what the instructions below declare is read (SPIR-V specification, §3 "Binary Form"
//! and §2.4 "Logical Layout of a Module"): `OpDecorate` / `OpMemberDecorate` (Binding,
//! DescriptorSet, SpecId, BuiltIn WorkgroupSize, Offset, ArrayStride, Block), the `OpType*`
//! declarations, `OpConstant*` / `OpSpecConstant*`, `OpVariable` and `OpExecutionMode(Id)`
//! `LocalSize(Id)`. Every declared resource variable is a binding, used or not.

use std::collections::HashMap;

use crate::error::{Error, Result};

/// The SPIR-V magic number (first word of a module).
const MAGIC: u32 = 0x0723_0203;

/// Opcodes read here (SPIR-V specification §3.49).
pub mod op {
    #![allow(missing_docs)]
    pub const NAME: u16 = 5;
    pub const EXECUTION_MODE: u16 = 16;
    pub const TYPE_BOOL: u16 = 20;
    pub const TYPE_INT: u16 = 21;
    pub const TYPE_FLOAT: u16 = 22;
    pub const TYPE_VECTOR: u16 = 23;
    pub const TYPE_MATRIX: u16 = 24;
    pub const TYPE_IMAGE: u16 = 25;
    pub const TYPE_SAMPLER: u16 = 26;
    pub const TYPE_SAMPLED_IMAGE: u16 = 27;
    pub const TYPE_ARRAY: u16 = 28;
    pub const TYPE_RUNTIME_ARRAY: u16 = 29;
    pub const TYPE_STRUCT: u16 = 30;
    pub const TYPE_POINTER: u16 = 32;
    pub const CONSTANT_TRUE: u16 = 41;
    pub const CONSTANT_FALSE: u16 = 42;
    pub const CONSTANT: u16 = 43;
    pub const CONSTANT_COMPOSITE: u16 = 44;
    pub const SPEC_CONSTANT_TRUE: u16 = 48;
    pub const SPEC_CONSTANT_FALSE: u16 = 49;
    pub const SPEC_CONSTANT: u16 = 50;
    pub const SPEC_CONSTANT_COMPOSITE: u16 = 51;
    pub const FUNCTION: u16 = 54;
    pub const FUNCTION_CALL: u16 = 57;
    pub const VARIABLE: u16 = 59;
    pub const DECORATE: u16 = 71;
    pub const MEMBER_DECORATE: u16 = 72;
    pub const LABEL: u16 = 248;
    pub const SWITCH: u16 = 251;
    pub const EXECUTION_MODE_ID: u16 = 331;
}

// Decorations (§3.20), storage classes (§3.7), built-ins (§3.21), execution modes (§3.6).
const DECORATION_SPEC_ID: u32 = 1;
const DECORATION_BLOCK: u32 = 2;
const DECORATION_BUFFER_BLOCK: u32 = 3;
const DECORATION_ARRAY_STRIDE: u32 = 6;
const DECORATION_BUILT_IN: u32 = 11;
const DECORATION_BINDING: u32 = 33;
const DECORATION_DESCRIPTOR_SET: u32 = 34;
const DECORATION_OFFSET: u32 = 35;
const STORAGE_UNIFORM_CONSTANT: u32 = 0;
const STORAGE_UNIFORM: u32 = 2;
const STORAGE_PUSH_CONSTANT: u32 = 9;
const STORAGE_STORAGE_BUFFER: u32 = 12;
const BUILT_IN_WORKGROUP_SIZE: u32 = 25;
const MODE_LOCAL_SIZE: u32 = 17;
const MODE_LOCAL_SIZE_ID: u32 = 38;

/// The SPIR-V words of `bytes` (a module as build.rs writes it: little-endian words).
pub fn words(shader: &str, bytes: &[u8]) -> Result<Vec<u32>> {
    ash::util::read_spv(&mut std::io::Cursor::new(bytes)).map_err(|e| Error::Shader {
        shader: shader.to_string(),
        message: format!("bad SPIR-V: {e}"),
    })
}

/// The instructions of a module after its 5-word header, as (opcode, operands).
pub fn instructions<'a>(
    shader: &'a str,
    words: &'a [u32],
) -> impl Iterator<Item = Result<(u16, &'a [u32])>> + 'a {
    let mut at = if words.first() == Some(&MAGIC) && words.len() >= 5 {
        5
    } else {
        usize::MAX
    };
    std::iter::from_fn(move || {
        if at == usize::MAX {
            at = words.len();
            return Some(Err(shader_error(
                shader,
                "not a SPIR-V module (bad header)",
            )));
        }
        if at >= words.len() {
            return None;
        }
        let count = (words[at] >> 16) as usize;
        let opcode = (words[at] & 0xffff) as u16;
        if count == 0 || at + count > words.len() {
            at = words.len();
            return Some(Err(shader_error(shader, "truncated instruction")));
        }
        let operands = &words[at + 1..at + count];
        at += count;
        Some(Ok((opcode, operands)))
    })
}

fn shader_error(shader: &str, message: impl Into<String>) -> Error {
    Error::Shader {
        shader: shader.to_string(),
        message: message.into(),
    }
}

/// The decoded literal string at the start of `operands` (nul-terminated UTF-8 in words).
pub fn literal_string(operands: &[u32]) -> String {
    let bytes: Vec<u8> = operands
        .iter()
        .flat_map(|w| w.to_le_bytes())
        .take_while(|b| *b != 0)
        .collect();
    String::from_utf8_lossy(&bytes).into_owned()
}

/// What a descriptor binding holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DescriptorKind {
    /// `buffer` (storage buffer).
    StorageBuffer,
    /// `uniform` block.
    UniformBuffer,
    /// `sampler2D` / `sampler2DArray` (combined image sampler).
    CombinedImageSampler,
    /// `texture2D` (sampled image without sampler).
    SampledImage,
    /// `image2D` / `image2DArray` with a declared format.
    StorageImage,
    /// `sampler`.
    Sampler,
}

/// One descriptor binding.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ReflectedBinding {
    /// Its name: the variable's (`sampler2D environment`), or for a block without an
    /// instance name the block's (`buffer GBufferBuf { ... };`); the passes bind by it.
    pub name: String,
    /// `layout(set = ...)`.
    pub set: u32,
    /// `layout(binding = ...)`.
    pub binding: u32,
    /// What it holds.
    pub kind: DescriptorKind,
    /// Descriptors in it (1 unless declared as an array).
    pub count: u32,
}

/// The scalar type of a specialization constant.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SpecType {
    /// `bool` (specialised with 0 or 1).
    Bool,
    /// 32-bit `int`.
    I32,
    /// 32-bit `uint`.
    U32,
    /// 32-bit `float` (specialised with its bits).
    F32,
}

/// One specialization constant (`layout(constant_id = ...)` or `local_size_*_id`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SpecConstant {
    /// Its `SpecId`.
    pub id: u32,
    /// Its type.
    pub ty: SpecType,
    /// Its default value as 32 bits.
    pub default: u32,
}

/// One dimension of the workgroup size: a literal, or a specialization constant's id with
/// its default.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LocalSizeDim {
    /// The size when not specialised.
    pub default: u32,
    /// The specialization constant that sets it, if any.
    pub spec_id: Option<u32>,
}

/// A compute shader's interface.
#[derive(Clone, Debug, PartialEq)]
pub struct Reflection {
    /// Every binding, sorted by (set, binding).
    pub bindings: Vec<ReflectedBinding>,
    /// The workgroup size.
    pub local_size: [LocalSizeDim; 3],
    /// Bytes of the push-constant block (0 without one).
    pub push_constant_size: u32,
    /// Every specialization constant, sorted by id.
    pub spec_constants: Vec<SpecConstant>,
}

impl Reflection {
    /// Reflects the module `words` of shader `shader` (named in errors).
    pub fn new(shader: &str, words: &[u32]) -> Result<Self> {
        Parser::default().parse(shader, words)
    }

    /// The specialization constant `id`, if the shader declares it.
    pub fn spec_constant(&self, id: u32) -> Option<&SpecConstant> {
        self.spec_constants.iter().find(|c| c.id == id)
    }

    /// The workgroup size once `values` ((id, value) pairs) specialise it.
    pub fn local_size_with(&self, values: &[(u32, u32)]) -> [u32; 3] {
        self.local_size.map(|d| {
            d.spec_id
                .and_then(|id| values.iter().rev().find(|(i, _)| *i == id))
                .map(|(_, v)| *v)
                .unwrap_or(d.default)
        })
    }
}

/// What the parser knows about one result id.
#[derive(Clone, Debug)]
enum Def {
    Bool,
    Int {
        width: u32,
        signed: bool,
    },
    Float {
        width: u32,
    },
    Vector {
        component: u32,
        count: u32,
    },
    Matrix {
        column: u32,
        count: u32,
    },
    Image {
        sampled: u32,
    },
    Sampler,
    SampledImage,
    /// `length` is the id of the constant holding the length.
    Array {
        element: u32,
        length: u32,
    },
    RuntimeArray,
    Struct {
        members: Vec<u32>,
    },
    Pointer {
        pointee: u32,
    },
    Constant {
        value: u32,
    },
    SpecConstant {
        ty: u32,
        value: u32,
    },
    Composite {
        constituents: Vec<u32>,
    },
    Variable {
        pointer: u32,
        storage: u32,
    },
}

#[derive(Default)]
struct Parser {
    defs: HashMap<u32, Def>,
    spec_ids: HashMap<u32, u32>,
    sets: HashMap<u32, u32>,
    bindings: HashMap<u32, u32>,
    blocks: HashMap<u32, u32>,
    array_strides: HashMap<u32, u32>,
    member_offsets: HashMap<(u32, u32), u32>,
    workgroup_size: Option<u32>,
    local_size: Option<[u32; 3]>,
    local_size_ids: Option<[u32; 3]>,
    variables: Vec<u32>,
    names: HashMap<u32, String>,
}

impl Parser {
    fn parse(mut self, shader: &str, words: &[u32]) -> Result<Reflection> {
        let err = |m: String| shader_error(shader, m);
        for inst in instructions(shader, words) {
            let (opcode, o) = inst?;
            let at = |i: usize| {
                o.get(i)
                    .copied()
                    .ok_or_else(|| err(format!("opcode {opcode} has too few operands")))
            };
            match opcode {
                op::DECORATE => {
                    let (target, decoration) = (at(0)?, at(1)?);
                    let table = match decoration {
                        DECORATION_SPEC_ID => Some(&mut self.spec_ids),
                        DECORATION_DESCRIPTOR_SET => Some(&mut self.sets),
                        DECORATION_BINDING => Some(&mut self.bindings),
                        DECORATION_ARRAY_STRIDE => Some(&mut self.array_strides),
                        _ => None,
                    };
                    if let Some(table) = table {
                        table.insert(target, at(2)?);
                    }
                    if decoration == DECORATION_BLOCK || decoration == DECORATION_BUFFER_BLOCK {
                        self.blocks.insert(target, decoration);
                    }
                    if decoration == DECORATION_BUILT_IN && at(2)? == BUILT_IN_WORKGROUP_SIZE {
                        self.workgroup_size = Some(target);
                    }
                }
                op::MEMBER_DECORATE if at(2)? == DECORATION_OFFSET => {
                    self.member_offsets.insert((at(0)?, at(1)?), at(3)?);
                }
                op::EXECUTION_MODE if at(1)? == MODE_LOCAL_SIZE => {
                    self.local_size = Some([at(2)?, at(3)?, at(4)?]);
                }
                op::EXECUTION_MODE_ID if at(1)? == MODE_LOCAL_SIZE_ID => {
                    self.local_size_ids = Some([at(2)?, at(3)?, at(4)?]);
                }
                op::NAME => {
                    let name = literal_string(o.get(1..).unwrap_or_default());
                    self.names.insert(at(0)?, name);
                }
                op::TYPE_BOOL => _ = self.defs.insert(at(0)?, Def::Bool),
                op::TYPE_INT => {
                    let def = Def::Int {
                        width: at(1)?,
                        signed: at(2)? != 0,
                    };
                    self.defs.insert(at(0)?, def);
                }
                op::TYPE_FLOAT => _ = self.defs.insert(at(0)?, Def::Float { width: at(1)? }),
                op::TYPE_VECTOR | op::TYPE_MATRIX => {
                    let (inner, count) = (at(1)?, at(2)?);
                    let def = if opcode == op::TYPE_VECTOR {
                        Def::Vector {
                            component: inner,
                            count,
                        }
                    } else {
                        Def::Matrix {
                            column: inner,
                            count,
                        }
                    };
                    self.defs.insert(at(0)?, def);
                }
                op::TYPE_IMAGE => _ = self.defs.insert(at(0)?, Def::Image { sampled: at(6)? }),
                op::TYPE_SAMPLER => _ = self.defs.insert(at(0)?, Def::Sampler),
                op::TYPE_SAMPLED_IMAGE => _ = self.defs.insert(at(0)?, Def::SampledImage),
                op::TYPE_ARRAY => {
                    // The length may be a specialization constant (a `shared` array): it is
                    // read only where a size or a descriptor count needs it.
                    let def = Def::Array {
                        element: at(1)?,
                        length: at(2)?,
                    };
                    self.defs.insert(at(0)?, def);
                }
                op::TYPE_RUNTIME_ARRAY => _ = self.defs.insert(at(0)?, Def::RuntimeArray),
                op::TYPE_STRUCT => {
                    let def = Def::Struct {
                        members: o.get(1..).unwrap_or_default().to_vec(),
                    };
                    self.defs.insert(at(0)?, def);
                }
                op::TYPE_POINTER => {
                    let def = Def::Pointer { pointee: at(2)? };
                    self.defs.insert(at(0)?, def);
                }
                op::CONSTANT | op::SPEC_CONSTANT => {
                    let (ty, value) = (at(0)?, at(2)?);
                    let def = if opcode == op::CONSTANT {
                        Def::Constant { value }
                    } else {
                        Def::SpecConstant { ty, value }
                    };
                    self.defs.insert(at(1)?, def);
                }
                op::CONSTANT_TRUE | op::CONSTANT_FALSE => {
                    let value = (opcode == op::CONSTANT_TRUE) as u32;
                    self.defs.insert(at(1)?, Def::Constant { value });
                }
                op::SPEC_CONSTANT_TRUE | op::SPEC_CONSTANT_FALSE => {
                    let value = (opcode == op::SPEC_CONSTANT_TRUE) as u32;
                    self.defs
                        .insert(at(1)?, Def::SpecConstant { ty: at(0)?, value });
                }
                op::CONSTANT_COMPOSITE | op::SPEC_CONSTANT_COMPOSITE => {
                    let def = Def::Composite {
                        constituents: o.get(2..).unwrap_or_default().to_vec(),
                    };
                    self.defs.insert(at(1)?, def);
                }
                op::VARIABLE => {
                    let def = Def::Variable {
                        pointer: at(0)?,
                        storage: at(2)?,
                    };
                    self.defs.insert(at(1)?, def);
                    self.variables.push(at(1)?);
                }
                _ => {}
            }
        }
        self.finish(shader)
    }

    fn finish(self, shader: &str) -> Result<Reflection> {
        let err = |m: String| shader_error(shader, m);
        let mut bindings = Vec::new();
        let mut push_constant_size = 0;
        for &v in &self.variables {
            let Some(Def::Variable { pointer, storage }) = self.defs.get(&v) else {
                continue;
            };
            let pointee = match self.defs.get(pointer) {
                Some(Def::Pointer { pointee, .. }) => *pointee,
                _ => return Err(err(format!("variable {v} is not of a pointer type"))),
            };
            match *storage {
                STORAGE_PUSH_CONSTANT => {
                    if push_constant_size != 0 {
                        return Err(err("more than one push-constant block".into()));
                    }
                    push_constant_size = self.size_of(shader, pointee)?;
                }
                STORAGE_UNIFORM_CONSTANT | STORAGE_UNIFORM | STORAGE_STORAGE_BUFFER => {
                    let (set, binding) = match (self.sets.get(&v), self.bindings.get(&v)) {
                        (Some(s), Some(b)) => (*s, *b),
                        _ => {
                            return Err(err(format!(
                                "resource variable {v} has no descriptor set or binding"
                            )))
                        }
                    };
                    let (element, count) = match self.defs.get(&pointee) {
                        Some(Def::Array { element, length }) => {
                            (*element, self.array_length(shader, pointee, *length)?)
                        }
                        Some(Def::RuntimeArray) => {
                            return Err(err(format!(
                                "binding {binding}: runtime descriptor arrays are not supported"
                            )))
                        }
                        _ => (pointee, 1),
                    };
                    let kind = match (self.defs.get(&element), *storage) {
                        (Some(Def::Struct { .. }), STORAGE_STORAGE_BUFFER) => {
                            DescriptorKind::StorageBuffer
                        }
                        (Some(Def::Struct { .. }), STORAGE_UNIFORM) => {
                            match self.blocks.get(&element) {
                                Some(&DECORATION_BUFFER_BLOCK) => DescriptorKind::StorageBuffer,
                                _ => DescriptorKind::UniformBuffer,
                            }
                        }
                        (Some(Def::SampledImage), _) => DescriptorKind::CombinedImageSampler,
                        (Some(Def::Image { sampled: 2 }), _) => DescriptorKind::StorageImage,
                        (Some(Def::Image { .. }), _) => DescriptorKind::SampledImage,
                        (Some(Def::Sampler), _) => DescriptorKind::Sampler,
                        (other, _) => {
                            return Err(err(format!(
                                "binding {binding}: unsupported resource type {other:?}"
                            )))
                        }
                    };
                    let name = self
                        .names
                        .get(&v)
                        .filter(|n| !n.is_empty())
                        .or_else(|| self.names.get(&element))
                        .cloned()
                        .unwrap_or_default();
                    bindings.push(ReflectedBinding {
                        name,
                        set,
                        binding,
                        kind,
                        count,
                    });
                }
                _ => {}
            }
        }
        bindings.sort_by_key(|b| (b.set, b.binding));
        if let Some(w) = bindings
            .windows(2)
            .find(|w| w[0].set == w[1].set && w[0].binding == w[1].binding)
        {
            return Err(err(format!(
                "set {} binding {} declared twice",
                w[0].set, w[0].binding
            )));
        }
        for (i, b) in bindings.iter().enumerate() {
            if b.name.is_empty() || bindings[..i].iter().any(|a| a.name == b.name) {
                return Err(err(format!(
                    "binding {} has no name of its own (\"{}\"): the passes bind by name",
                    b.binding, b.name
                )));
            }
        }

        let mut spec_constants = Vec::new();
        for (&result, &id) in &self.spec_ids {
            let Some(Def::SpecConstant { ty, value }) = self.defs.get(&result) else {
                continue;
            };
            let ty = match self.defs.get(ty) {
                Some(Def::Bool) => SpecType::Bool,
                Some(Def::Int {
                    width: 32,
                    signed: true,
                }) => SpecType::I32,
                Some(Def::Int {
                    width: 32,
                    signed: false,
                }) => SpecType::U32,
                Some(Def::Float { width: 32 }) => SpecType::F32,
                other => {
                    return Err(err(format!(
                        "specialization constant {id} of unsupported type {other:?}"
                    )))
                }
            };
            spec_constants.push(SpecConstant {
                id,
                ty,
                default: *value,
            });
        }
        spec_constants.sort_by_key(|c| c.id);
        if let Some(w) = spec_constants.windows(2).find(|w| w[0].id == w[1].id) {
            return Err(err(format!("specialization id {} declared twice", w[0].id)));
        }

        // The WorkgroupSize built-in overrides the execution mode (SPIR-V §3.21).
        let dims = match (self.workgroup_size, self.local_size_ids) {
            (Some(w), _) => match self.defs.get(&w) {
                Some(Def::Composite { constituents }) if constituents.len() == 3 => {
                    Some([constituents[0], constituents[1], constituents[2]])
                }
                _ => return Err(err("WorkgroupSize is not a 3-component constant".into())),
            },
            (None, ids) => ids,
        };
        let local_size = match (dims, self.local_size) {
            (Some(ids), _) => {
                let mut out = [LocalSizeDim {
                    default: 1,
                    spec_id: None,
                }; 3];
                for (d, id) in out.iter_mut().zip(ids) {
                    *d = match self.defs.get(&id) {
                        Some(Def::Constant { value, .. }) => LocalSizeDim {
                            default: *value,
                            spec_id: None,
                        },
                        Some(Def::SpecConstant { value, .. }) => LocalSizeDim {
                            default: *value,
                            spec_id: self.spec_ids.get(&id).copied(),
                        },
                        _ => return Err(err(format!("workgroup size from unknown id {id}"))),
                    };
                }
                out
            }
            (None, Some(size)) => size.map(|default| LocalSizeDim {
                default,
                spec_id: None,
            }),
            (None, None) => return Err(err("no workgroup size (not a compute shader?)".into())),
        };
        Ok(Reflection {
            bindings,
            local_size,
            push_constant_size,
            spec_constants,
        })
    }

    /// The length of array type `array`, held by constant `length`.
    fn array_length(&self, shader: &str, array: u32, length: u32) -> Result<u32> {
        match self.defs.get(&length) {
            Some(Def::Constant { value, .. }) => Ok(*value),
            _ => Err(shader_error(
                shader,
                format!("array type {array} has no literal length"),
            )),
        }
    }

    /// Bytes of type `ty` in an explicitly laid out block: a struct ends at its furthest
    /// member (offset + size), an array is its length times its stride.
    fn size_of(&self, shader: &str, ty: u32) -> Result<u32> {
        let err = |m: String| shader_error(shader, m);
        Ok(match self.defs.get(&ty) {
            Some(Def::Int { width, .. }) | Some(Def::Float { width }) => width / 8,
            Some(Def::Vector { component, count }) => count * self.size_of(shader, *component)?,
            Some(Def::Matrix { column, count }) => count * self.size_of(shader, *column)?,
            Some(Def::Array { element, length }) => {
                let stride = match self.array_strides.get(&ty) {
                    Some(s) => *s,
                    None => self.size_of(shader, *element)?,
                };
                self.array_length(shader, ty, *length)? * stride
            }
            Some(Def::Struct { members }) => {
                let mut end = 0;
                for (i, m) in members.iter().enumerate() {
                    let offset = self
                        .member_offsets
                        .get(&(ty, i as u32))
                        .copied()
                        .ok_or_else(|| err(format!("struct {ty} member {i} has no offset")))?;
                    end = end.max(offset + self.size_of(shader, *m)?);
                }
                end
            }
            other => return Err(err(format!("push constant of unsized type {other:?}"))),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::passes::spirv;

    fn reflect(name: &str, spirv: &[u8]) -> Reflection {
        Reflection::new(name, &words(name, spirv).unwrap()).unwrap()
    }

    #[test]
    fn reflects_the_fit_shader() {
        let r = reflect("sg_fit", spirv::SG_FIT);
        assert_eq!(r.bindings.len(), 10);
        // Named by the variable (the sampler) or, for an unnamed block, by the block.
        let names: Vec<&str> = r.bindings.iter().map(|b| b.name.as_str()).collect();
        assert_eq!(
            names,
            [
                "source_map",
                "FitGrid",
                "Scratch",
                "Lobes",
                "State",
                "Normal",
                "Stats",
                "Candidates",
                "Levels",
                "Hemisphere"
            ]
        );
        assert_eq!(r.bindings[0].kind, DescriptorKind::CombinedImageSampler);
        for (i, b) in r.bindings.iter().enumerate() {
            assert_eq!((b.set, b.binding, b.count), (0, i as u32, 1));
            if i > 0 {
                assert_eq!(b.kind, DescriptorKind::StorageBuffer, "binding {i}");
            }
        }
        assert_eq!(
            r.push_constant_size,
            std::mem::size_of::<crate::layouts::FitParams>() as u32
        );
        assert_eq!(r.local_size[0].spec_id, Some(0));
        assert_eq!(
            (r.local_size[1].spec_id, r.local_size[1].default),
            (None, 1)
        );
        assert_eq!(
            (r.local_size[2].spec_id, r.local_size[2].default),
            (None, 1)
        );
        assert_eq!(r.local_size_with(&[(0, 256)]), [256, 1, 1]);
        let ids: Vec<u32> = r.spec_constants.iter().map(|c| c.id).collect();
        assert_eq!(ids, [0, 1, 2, 3, 4]);
        assert!(r.spec_constants.iter().all(|c| c.ty == SpecType::U32));
    }

    #[test]
    fn reflects_images_and_typed_constants() {
        let table = reflect("azimuthal_table", spirv::AZIMUTHAL_TABLE);
        assert_eq!(table.bindings.len(), 1);
        assert_eq!(table.bindings[0].kind, DescriptorKind::StorageImage);
        assert_eq!(table.spec_constant(2).map(|c| c.ty), Some(SpecType::I32));
        assert_eq!(table.local_size_with(&[(0, 8), (1, 4)]), [8, 4, 1]);

        let shade = reflect("shade", spirv::SHADE);
        let kinds: Vec<DescriptorKind> = shade.bindings.iter().map(|b| b.kind).collect();
        use DescriptorKind::*;
        let paper = [
            StorageBuffer,
            UniformBuffer,
            CombinedImageSampler,
            CombinedImageSampler,
            StorageBuffer,
            StorageBuffer,
        ];
        assert_eq!(kinds, paper);
        let full = reflect("shade_full", spirv::SHADE_FULL);
        let kinds: Vec<DescriptorKind> = full.bindings.iter().map(|b| b.kind).collect();
        assert_eq!(
            kinds,
            [&paper[..], &[StorageBuffer, StorageBuffer]].concat()
        );
        assert_eq!(full.spec_constant(14).map(|c| c.ty), Some(SpecType::F32));
        assert_eq!(shade.spec_constant(14), None);
        assert_eq!(shade.spec_constant(4).map(|c| c.ty), Some(SpecType::Bool));
        assert_eq!(shade.spec_constant(4).map(|c| c.default), Some(1));
        assert_eq!(shade.spec_constant(7).map(|c| c.default), Some(0));

        let mc = reflect("monte_carlo", spirv::MONTE_CARLO);
        assert_eq!(mc.spec_constant(2).map(|c| c.ty), Some(SpecType::F32));
        assert_eq!(
            mc.spec_constant(2).map(|c| f32::from_bits(c.default)),
            Some(0.05)
        );
    }

    #[test]
    fn every_push_block_matches_its_rust_struct() {
        use crate::layouts::*;
        use std::mem::size_of;
        for (name, spirv, size) in [
            (
                "azimuthal_table",
                spirv::AZIMUTHAL_TABLE,
                size_of::<TableParams>(),
            ),
            (
                "background",
                spirv::BACKGROUND,
                size_of::<BackgroundParams>(),
            ),
            ("composite", spirv::COMPOSITE, size_of::<CompositeParams>()),
            (
                "gbuffer_import",
                spirv::GBUFFER_IMPORT,
                size_of::<ImageIoParams>(),
            ),
            (
                "radiance_export",
                spirv::RADIANCE_EXPORT,
                size_of::<ImageIoParams>(),
            ),
            ("gbuffer", spirv::GBUFFER, size_of::<GBufferParams>()),
            (
                "monte_carlo",
                spirv::MONTE_CARLO,
                size_of::<MonteCarloParams>(),
            ),
            ("raster", spirv::RASTER, size_of::<GBufferParams>()),
            ("reference", spirv::REFERENCE, size_of::<ReferenceParams>()),
            ("sg_fit", spirv::SG_FIT, size_of::<FitParams>()),
            ("shade", spirv::SHADE, size_of::<ShadeParams>()),
            ("shade_full", spirv::SHADE_FULL, size_of::<ShadeParams>()),
        ] {
            assert_eq!(
                reflect(name, spirv).push_constant_size,
                size as u32,
                "{name}"
            );
        }
    }

    #[test]
    fn bad_modules_are_errors_naming_the_shader() {
        let e = Reflection::new("broken", &[1, 2, 3])
            .unwrap_err()
            .to_string();
        assert!(e.contains("broken") && e.contains("header"), "{e}");
        let mut w = words("shade", spirv::SHADE).unwrap();
        // The first instruction claims more words than the module has.
        w[5] = (0xffff << 16) | (w[5] & 0xffff);
        let e = Reflection::new("shade", &w).unwrap_err().to_string();
        assert!(e.contains("shade") && e.contains("truncated"), "{e}");
        let e = words("odd", &[0u8; 7]).unwrap_err().to_string();
        assert!(e.contains("odd"), "{e}");
    }
}
