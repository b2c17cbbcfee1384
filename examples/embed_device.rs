//! sgcloth inside an application's own Vulkan device.
//!
//! The application creates its instance (with the validation layer when it is installed),
//! device, queue and gpu-allocator, fills a G-buffer (a sphere of satin, three RGBA32F
//! storage images) by its own upload, and records sgcloth's shading into its own command
//! buffer; it then copies the radiance image back and writes it as EXR and PNG.
//!
//! ```text
//! cargo run --release --example embed_device -- [OUT.exr]
//! ```
//!
//! Exits non-zero on any error or validation message.

use std::ffi::c_void;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};

use ash::vk;
use gpu_allocator::vulkan::{
    Allocation, AllocationCreateDesc, AllocationScheme, Allocator, AllocatorCreateDesc,
};
use gpu_allocator::MemoryLocation;

use sgcloth::embed::{ClothShading, GBufferImages, ShadingSettings};
use sgcloth::envmap::{self, NonFinitePolicy};
use sgcloth::fabric::Fabric;
use sgcloth::gpu::{Context, ExternalDevice};

const W: u32 = 256;
const H: u32 = 256;
const FORMAT: vk::Format = vk::Format::R32G32B32A32_SFLOAT;
const COLOR: vk::ImageSubresourceRange = vk::ImageSubresourceRange {
    aspect_mask: vk::ImageAspectFlags::COLOR,
    base_mip_level: 0,
    level_count: 1,
    base_array_layer: 0,
    layer_count: 1,
};

type Result<T> = std::result::Result<T, Box<dyn std::error::Error>>;

unsafe extern "system" fn on_message(
    _: vk::DebugUtilsMessageSeverityFlagsEXT,
    _: vk::DebugUtilsMessageTypeFlagsEXT,
    data: *const vk::DebugUtilsMessengerCallbackDataEXT<'_>,
    user: *mut c_void,
) -> vk::Bool32 {
    // SAFETY: the loader passes valid data; `user` is the log below, alive until the
    // messenger is destroyed.
    unsafe {
        if let (Some(data), Some(log)) = (data.as_ref(), (user as *const Mutex<u32>).as_ref()) {
            let msg = data.message_as_c_str().unwrap_or_default();
            eprintln!("validation: {}", msg.to_string_lossy());
            *log.lock().unwrap_or_else(|p| p.into_inner()) += 1;
        }
    }
    vk::FALSE
}

/// The application's G-buffer: a sphere seen from +z (normal and coverage, tangent along
/// the parallels, view and depth), background around it.
fn gbuffer() -> [Vec<[f32; 4]>; 3] {
    let mut fields = [Vec::new(), Vec::new(), Vec::new()];
    for j in 0..H {
        for i in 0..W {
            let x = 2.0 * (i as f32 + 0.5) / W as f32 - 1.0;
            let y = 1.0 - 2.0 * (j as f32 + 0.5) / H as f32;
            let r2 = x * x + y * y;
            let (n, t, v) = if r2 < 0.81 {
                let z = (1.0 - r2).sqrt();
                ([x, y, z, 1.0], [z, 0.0, -x, 0.0], [0.0, 0.0, 1.0, 3.0])
            } else {
                ([0.0; 4], [0.0; 4], [0.0, 0.0, 1.0, 0.0])
            };
            fields[0].push(n);
            fields[1].push(t);
            fields[2].push(v);
        }
    }
    fields
}

fn barrier<'a>(
    image: vk::Image,
    layouts: (vk::ImageLayout, vk::ImageLayout),
    access: (vk::AccessFlags, vk::AccessFlags),
) -> vk::ImageMemoryBarrier<'a> {
    vk::ImageMemoryBarrier::default()
        .image(image)
        .old_layout(layouts.0)
        .new_layout(layouts.1)
        .src_access_mask(access.0)
        .dst_access_mask(access.1)
        .src_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
        .dst_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
        .subresource_range(COLOR)
}

fn region() -> vk::BufferImageCopy {
    vk::BufferImageCopy::default()
        .image_subresource(vk::ImageSubresourceLayers {
            aspect_mask: vk::ImageAspectFlags::COLOR,
            mip_level: 0,
            base_array_layer: 0,
            layer_count: 1,
        })
        .image_extent(vk::Extent3D {
            width: W,
            height: H,
            depth: 1,
        })
}

fn main() -> Result<()> {
    let out = std::env::args().nth(1).map_or_else(
        || std::env::temp_dir().join("embed_device.exr"),
        PathBuf::from,
    );
    let messages = Arc::new(Mutex::new(0u32));
    // SAFETY: every Vulkan call gets valid, live arguments; objects are destroyed in
    // reverse order of creation once the queue is idle.
    unsafe {
        // --- The application's own instance, device, queue and allocator.
        let entry = ash::Entry::load()?;
        let validation = c"VK_LAYER_KHRONOS_validation";
        let has_layer = entry
            .enumerate_instance_layer_properties()?
            .iter()
            .any(|l| l.layer_name_as_c_str() == Ok(validation));
        let layers: Vec<_> = has_layer
            .then_some(validation.as_ptr())
            .into_iter()
            .collect();
        let extensions = [ash::ext::debug_utils::NAME.as_ptr()];
        let app = vk::ApplicationInfo::default().api_version(vk::API_VERSION_1_2);
        let sync = [vk::ValidationFeatureEnableEXT::SYNCHRONIZATION_VALIDATION];
        let mut features = vk::ValidationFeaturesEXT::default().enabled_validation_features(&sync);
        let mut info = vk::InstanceCreateInfo::default()
            .application_info(&app)
            .enabled_layer_names(&layers)
            .enabled_extension_names(&extensions);
        if has_layer {
            info = info.push_next(&mut features);
        }
        let instance = entry.create_instance(&info, None)?;
        let debug = ash::ext::debug_utils::Instance::new(&entry, &instance);
        let messenger = debug.create_debug_utils_messenger(
            &vk::DebugUtilsMessengerCreateInfoEXT::default()
                .message_severity(
                    vk::DebugUtilsMessageSeverityFlagsEXT::ERROR
                        | vk::DebugUtilsMessageSeverityFlagsEXT::WARNING,
                )
                .message_type(vk::DebugUtilsMessageTypeFlagsEXT::VALIDATION)
                .pfn_user_callback(Some(on_message))
                .user_data(Arc::as_ptr(&messages) as *mut c_void),
            None,
        )?;
        let (physical, family) = instance
            .enumerate_physical_devices()?
            .into_iter()
            .find_map(|pd| {
                let families = instance.get_physical_device_queue_family_properties(pd);
                let f = families
                    .iter()
                    .position(|f| f.queue_flags.contains(vk::QueueFlags::COMPUTE))?;
                Some((pd, f as u32))
            })
            .ok_or("no Vulkan device with a compute queue")?;
        let priorities = [1.0];
        let queues = [vk::DeviceQueueCreateInfo::default()
            .queue_family_index(family)
            .queue_priorities(&priorities)];
        let device = instance.create_device(
            physical,
            &vk::DeviceCreateInfo::default().queue_create_infos(&queues),
            None,
        )?;
        let queue = device.get_device_queue(family, 0);
        let pool = device.create_command_pool(
            &vk::CommandPoolCreateInfo::default().queue_family_index(family),
            None,
        )?;
        let allocator = Arc::new(Mutex::new(Allocator::new(&AllocatorCreateDesc {
            instance: instance.clone(),
            device: device.clone(),
            physical_device: physical,
            debug_settings: Default::default(),
            buffer_device_address: false,
            allocation_sizes: Default::default(),
        })?));
        let allocate = |name: &str, req, location| -> Result<Allocation> {
            let mut a = allocator.lock().map_err(|_| "allocator poisoned")?;
            Ok(a.allocate(&AllocationCreateDesc {
                name,
                requirements: req,
                location,
                linear: location != MemoryLocation::GpuOnly,
                allocation_scheme: AllocationScheme::GpuAllocatorManaged,
            })?)
        };

        // --- Its images: three G-buffer fields and the radiance, RGBA32F, storage usage.
        let mut images = Vec::new();
        for name in ["normal", "tangent", "view", "radiance"] {
            let image = device.create_image(
                &vk::ImageCreateInfo::default()
                    .image_type(vk::ImageType::TYPE_2D)
                    .format(FORMAT)
                    .extent(vk::Extent3D {
                        width: W,
                        height: H,
                        depth: 1,
                    })
                    .mip_levels(1)
                    .array_layers(1)
                    .samples(vk::SampleCountFlags::TYPE_1)
                    .usage(
                        vk::ImageUsageFlags::STORAGE
                            | vk::ImageUsageFlags::TRANSFER_DST
                            | vk::ImageUsageFlags::TRANSFER_SRC,
                    ),
                None,
            )?;
            let memory = allocate(
                name,
                device.get_image_memory_requirements(image),
                MemoryLocation::GpuOnly,
            )?;
            device.bind_image_memory(image, memory.memory(), memory.offset())?;
            let view = device.create_image_view(
                &vk::ImageViewCreateInfo::default()
                    .image(image)
                    .view_type(vk::ImageViewType::TYPE_2D)
                    .format(FORMAT)
                    .subresource_range(COLOR),
                None,
            )?;
            images.push((image, view, memory));
        }
        // One host-visible buffer: the three fields to upload, then the radiance read back.
        let bytes = (W * H * 16) as usize;
        let buffer = device.create_buffer(
            &vk::BufferCreateInfo::default()
                .size(3 * bytes as u64)
                .usage(vk::BufferUsageFlags::TRANSFER_SRC | vk::BufferUsageFlags::TRANSFER_DST),
            None,
        )?;
        let mut buffer_memory = allocate(
            "staging",
            device.get_buffer_memory_requirements(buffer),
            MemoryLocation::CpuToGpu,
        )?;
        device.bind_buffer_memory(buffer, buffer_memory.memory(), buffer_memory.offset())?;
        let mapped = buffer_memory
            .mapped_slice_mut()
            .ok_or("staging not mapped")?;
        for (k, field) in gbuffer().iter().enumerate() {
            mapped[k * bytes..(k + 1) * bytes].copy_from_slice(bytemuck::cast_slice(field));
        }

        // --- sgcloth on the application's device: table, fit and pipelines, built once.
        let ctx = Context::from_external(ExternalDevice {
            entry: entry.clone(),
            instance: instance.clone(),
            physical_device: physical,
            device: device.clone(),
            queue_family: family,
            queue,
            allocator: Some(allocator.clone()),
        })?;
        let map = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("assets/envmaps/sunrise.exr");
        let env = envmap::load(&map, NonFinitePolicy::Error)?;
        let fabric = Fabric::preset("satin-charmeuse")?;
        let shading = ClothShading::new(&ctx, &env, &ShadingSettings::new(W, H, fabric))?;
        let target = shading.target(
            &GBufferImages {
                normal_coverage: images[0].1,
                tangent: images[1].1,
                view: images[2].1,
            },
            images[3].1,
        )?;

        // --- One frame in the application's command buffer: upload, shade, read back.
        let cmd = device.allocate_command_buffers(
            &vk::CommandBufferAllocateInfo::default()
                .command_pool(pool)
                .level(vk::CommandBufferLevel::PRIMARY)
                .command_buffer_count(1),
        )?[0];
        device.begin_command_buffer(cmd, &vk::CommandBufferBeginInfo::default())?;
        let undefined_to = |layout, access| {
            images
                .iter()
                .map(move |i| barrier(i.0, (vk::ImageLayout::UNDEFINED, layout), access))
        };
        let to_dst: Vec<_> = undefined_to(
            vk::ImageLayout::TRANSFER_DST_OPTIMAL,
            (vk::AccessFlags::empty(), vk::AccessFlags::TRANSFER_WRITE),
        )
        .take(3)
        .collect();
        let stages = (
            vk::PipelineStageFlags::TOP_OF_PIPE,
            vk::PipelineStageFlags::TRANSFER,
        );
        device.cmd_pipeline_barrier(
            cmd,
            stages.0,
            stages.1,
            Default::default(),
            &[],
            &[],
            &to_dst,
        );
        for (k, image) in images.iter().take(3).enumerate() {
            let from = region().buffer_offset((k * bytes) as u64);
            let dst = vk::ImageLayout::TRANSFER_DST_OPTIMAL;
            device.cmd_copy_buffer_to_image(cmd, buffer, image.0, dst, &[from]);
        }
        // What sgcloth expects before: G-buffer writes visible to compute reads, the output
        // ready for compute writes, all in GENERAL.
        let mut before: Vec<_> = images[..3]
            .iter()
            .map(|i| {
                barrier(
                    i.0,
                    (
                        vk::ImageLayout::TRANSFER_DST_OPTIMAL,
                        vk::ImageLayout::GENERAL,
                    ),
                    (
                        vk::AccessFlags::TRANSFER_WRITE,
                        vk::AccessFlags::SHADER_READ,
                    ),
                )
            })
            .collect();
        before.push(barrier(
            images[3].0,
            (vk::ImageLayout::UNDEFINED, vk::ImageLayout::GENERAL),
            (vk::AccessFlags::empty(), vk::AccessFlags::SHADER_WRITE),
        ));
        let compute = vk::PipelineStageFlags::COMPUTE_SHADER;
        let transfer = vk::PipelineStageFlags::TRANSFER;
        device.cmd_pipeline_barrier(
            cmd,
            transfer,
            compute,
            Default::default(),
            &[],
            &[],
            &before,
        );
        shading.record(cmd, &target)?;
        // After: compute-shader writes of the output, then the application's copy.
        let after = [barrier(
            images[3].0,
            (
                vk::ImageLayout::GENERAL,
                vk::ImageLayout::TRANSFER_SRC_OPTIMAL,
            ),
            (
                vk::AccessFlags::SHADER_WRITE,
                vk::AccessFlags::TRANSFER_READ,
            ),
        )];
        device.cmd_pipeline_barrier(cmd, compute, transfer, Default::default(), &[], &[], &after);
        // The upload's reads of the buffer are done before it is overwritten.
        let reuse = [vk::MemoryBarrier::default()];
        device.cmd_pipeline_barrier(
            cmd,
            transfer,
            transfer,
            Default::default(),
            &reuse,
            &[],
            &[],
        );
        let src = vk::ImageLayout::TRANSFER_SRC_OPTIMAL;
        device.cmd_copy_image_to_buffer(cmd, images[3].0, src, buffer, &[region()]);
        let host = [vk::MemoryBarrier::default()
            .src_access_mask(vk::AccessFlags::TRANSFER_WRITE)
            .dst_access_mask(vk::AccessFlags::HOST_READ)];
        let host_stage = vk::PipelineStageFlags::HOST;
        device.cmd_pipeline_barrier(
            cmd,
            transfer,
            host_stage,
            Default::default(),
            &host,
            &[],
            &[],
        );
        device.end_command_buffer(cmd)?;
        let cmds = [cmd];
        let fence = device.create_fence(&vk::FenceCreateInfo::default(), None)?;
        device.queue_submit(
            queue,
            &[vk::SubmitInfo::default().command_buffers(&cmds)],
            fence,
        )?;
        device.wait_for_fences(&[fence], true, u64::MAX)?;
        let mapped = buffer_memory.mapped_slice().ok_or("staging not mapped")?;
        let rgba: Vec<[f32; 4]> = bytemuck::cast_slice(&mapped[..bytes]).to_vec();
        sgcloth::output::write_exr_rgba(&out, W, H, &rgba)?;
        let png = out.with_extension("png");
        let exposure = sgcloth::output::auto_exposure(&rgba);
        sgcloth::output::write_png_tonemapped(&png, W, H, &rgba, exposure)?;
        let covered = rgba.iter().filter(|p| p[3] > 0.0).count();
        println!(
            "sgcloth in the application's device on {}: {W}x{H}, {covered} covered pixels -> \
             {} and {}",
            ctx.describe(),
            out.display(),
            png.display()
        );

        // --- Teardown: sgcloth's objects, then the application's.
        drop((target, shading, ctx));
        device.destroy_fence(fence, None);
        device.free_command_buffers(pool, &cmds);
        device.destroy_buffer(buffer, None);
        let mut a = allocator.lock().map_err(|_| "allocator poisoned")?;
        a.free(buffer_memory)?;
        for (image, view, memory) in images {
            device.destroy_image_view(view, None);
            device.destroy_image(image, None);
            a.free(memory)?;
        }
        drop(a);
        drop(Arc::try_unwrap(allocator).map_err(|_| "the allocator is still shared")?);
        device.destroy_command_pool(pool, None);
        device.destroy_device(None);
        debug.destroy_debug_utils_messenger(messenger, None);
        instance.destroy_instance(None);
    }
    let count = *messages.lock().unwrap_or_else(|p| p.into_inner());
    if count > 0 {
        return Err(format!("{count} validation messages").into());
    }
    Ok(())
}
