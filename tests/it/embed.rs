//! The library in an application's own Vulkan device (`sgcloth::embed`): the application
//! creates its instance (validation and synchronisation validation on, its own messenger),
//! device, allocator and images, uploads a G-buffer by its own copy, records sgcloth's shading
//! into its own command buffer, submits it and reads the image back. The image must equal
//! `render` on the same G-buffer and lobes through sgcloth's own context; the validation
//! layer must report nothing, the objects sgcloth created on the application's device
//! included (reported as leaks when the application destroys its device).

use std::ffi::c_void;
use std::sync::{Arc, Mutex};

use ash::vk;
use gpu_allocator::vulkan::{
    Allocation, AllocationCreateDesc, AllocationScheme, Allocator, AllocatorCreateDesc,
};
use gpu_allocator::MemoryLocation;

use crate::common;

use sgcloth::config::{LobeSource, ShadeConfig};
use sgcloth::embed::{ClothShading, GBufferImages, ShadingSettings};
use sgcloth::envmap::EnvMap;
use sgcloth::fabric::{Fabric, Scattering};
use sgcloth::gpu::{Context, ExternalDevice};
use sgcloth::layouts::GpuGBufferTexel;
use sgcloth::passes::gbuffer::GBufferInput;
use sgcloth::render::{render, SceneSettings};
use sgcloth::sg::Lobe;

const FORMAT: vk::Format = vk::Format::R32G32B32A32_SFLOAT;

unsafe extern "system" fn on_message(
    _severity: vk::DebugUtilsMessageSeverityFlagsEXT,
    _types: vk::DebugUtilsMessageTypeFlagsEXT,
    data: *const vk::DebugUtilsMessengerCallbackDataEXT<'_>,
    user: *mut c_void,
) -> vk::Bool32 {
    if data.is_null() || user.is_null() {
        return vk::FALSE;
    }
    // SAFETY: the loader passes valid data; `user` is the application's live message log.
    let (msg, log) = unsafe {
        (
            (*data)
                .message_as_c_str()
                .map(|m| m.to_string_lossy().into_owned())
                .unwrap_or_default(),
            &*(user as *const Mutex<Vec<String>>),
        )
    };
    eprintln!("application's validation: {msg}");
    if let Ok(mut m) = log.lock() {
        m.push(msg);
    }
    vk::FALSE
}

/// The application: its own instance, validation messenger, device, queue, pool and
/// allocator, as an embedding renderer would have them.
struct App {
    _entry: ash::Entry,
    instance: ash::Instance,
    debug: ash::ext::debug_utils::Instance,
    messenger: vk::DebugUtilsMessengerEXT,
    messages: Arc<Mutex<Vec<String>>>,
    physical: vk::PhysicalDevice,
    device: ash::Device,
    family: u32,
    queue: vk::Queue,
    pool: vk::CommandPool,
    allocator: Option<Arc<Mutex<Allocator>>>,
}

impl App {
    fn new() -> App {
        // SAFETY: the tests need a Vulkan loader; every call below gets valid arguments.
        unsafe {
            let entry = ash::Entry::load().expect("Vulkan loader");
            let messages = Arc::new(Mutex::new(Vec::new()));
            let layers = [c"VK_LAYER_KHRONOS_validation".as_ptr()];
            let extensions = [ash::ext::debug_utils::NAME.as_ptr()];
            let app_info = vk::ApplicationInfo::default().api_version(vk::API_VERSION_1_2);
            let enables = [vk::ValidationFeatureEnableEXT::SYNCHRONIZATION_VALIDATION];
            let mut features =
                vk::ValidationFeaturesEXT::default().enabled_validation_features(&enables);
            let info = vk::InstanceCreateInfo::default()
                .application_info(&app_info)
                .enabled_layer_names(&layers)
                .enabled_extension_names(&extensions)
                .push_next(&mut features);
            let instance = entry.create_instance(&info, None).expect("instance");
            let debug = ash::ext::debug_utils::Instance::new(&entry, &instance);
            let messenger_info = vk::DebugUtilsMessengerCreateInfoEXT::default()
                .message_severity(
                    vk::DebugUtilsMessageSeverityFlagsEXT::ERROR
                        | vk::DebugUtilsMessageSeverityFlagsEXT::WARNING,
                )
                .message_type(
                    vk::DebugUtilsMessageTypeFlagsEXT::GENERAL
                        | vk::DebugUtilsMessageTypeFlagsEXT::VALIDATION,
                )
                .pfn_user_callback(Some(on_message))
                .user_data(Arc::as_ptr(&messages) as *mut c_void);
            let messenger = debug
                .create_debug_utils_messenger(&messenger_info, None)
                .expect("messenger");
            let (physical, family) = instance
                .enumerate_physical_devices()
                .expect("devices")
                .into_iter()
                .find_map(|pd| {
                    instance
                        .get_physical_device_queue_family_properties(pd)
                        .iter()
                        .position(|f| f.queue_flags.contains(vk::QueueFlags::COMPUTE))
                        .map(|f| (pd, f as u32))
                })
                .expect("a compute device");
            let priorities = [1.0];
            let queues = [vk::DeviceQueueCreateInfo::default()
                .queue_family_index(family)
                .queue_priorities(&priorities)];
            let device = instance
                .create_device(
                    physical,
                    &vk::DeviceCreateInfo::default().queue_create_infos(&queues),
                    None,
                )
                .expect("device");
            let queue = device.get_device_queue(family, 0);
            let pool = device
                .create_command_pool(
                    &vk::CommandPoolCreateInfo::default().queue_family_index(family),
                    None,
                )
                .expect("pool");
            let allocator = Allocator::new(&AllocatorCreateDesc {
                instance: instance.clone(),
                device: device.clone(),
                physical_device: physical,
                debug_settings: Default::default(),
                buffer_device_address: false,
                allocation_sizes: Default::default(),
            })
            .expect("allocator");
            App {
                _entry: entry,
                instance,
                debug,
                messenger,
                messages,
                physical,
                device,
                family,
                queue,
                pool,
                allocator: Some(Arc::new(Mutex::new(allocator))),
            }
        }
    }

    /// The device as sgcloth takes it, with the application's allocator or without.
    fn external(&self, share_allocator: bool) -> ExternalDevice {
        ExternalDevice {
            entry: self._entry.clone(),
            instance: self.instance.clone(),
            physical_device: self.physical,
            device: self.device.clone(),
            queue_family: self.family,
            queue: self.queue,
            allocator: share_allocator.then(|| self.allocator.clone().expect("allocator")),
        }
    }

    fn allocate(&self, name: &str, requirements: vk::MemoryRequirements, cpu: bool) -> Allocation {
        let location = if cpu {
            MemoryLocation::CpuToGpu
        } else {
            MemoryLocation::GpuOnly
        };
        let mut a = self
            .allocator
            .as_ref()
            .expect("allocator")
            .lock()
            .expect("lock");
        a.allocate(&AllocationCreateDesc {
            name,
            requirements,
            location,
            linear: cpu,
            allocation_scheme: AllocationScheme::GpuAllocatorManaged,
        })
        .expect("allocation")
    }

    fn free(&self, allocation: Allocation) {
        let mut a = self
            .allocator
            .as_ref()
            .expect("allocator")
            .lock()
            .expect("lock");
        a.free(allocation).expect("free");
    }

    /// Records `record` into a fresh command buffer, submits it and waits.
    fn run(&self, record: impl FnOnce(vk::CommandBuffer)) {
        // SAFETY: valid pool and queue; the buffer is freed after the wait.
        unsafe {
            let info = vk::CommandBufferAllocateInfo::default()
                .command_pool(self.pool)
                .level(vk::CommandBufferLevel::PRIMARY)
                .command_buffer_count(1);
            let cmd = self.device.allocate_command_buffers(&info).expect("cmd")[0];
            self.device
                .begin_command_buffer(cmd, &vk::CommandBufferBeginInfo::default())
                .expect("begin");
            record(cmd);
            self.device.end_command_buffer(cmd).expect("end");
            let fence = self
                .device
                .create_fence(&vk::FenceCreateInfo::default(), None)
                .expect("fence");
            let cmds = [cmd];
            self.device
                .queue_submit(
                    self.queue,
                    &[vk::SubmitInfo::default().command_buffers(&cmds)],
                    fence,
                )
                .expect("submit");
            self.device
                .wait_for_fences(&[fence], true, u64::MAX)
                .expect("wait");
            self.device.destroy_fence(fence, None);
            self.device.free_command_buffers(self.pool, &cmds);
        }
    }

    /// Records a pipeline barrier from `src` to `dst` stages.
    fn barrier(
        &self,
        cmd: vk::CommandBuffer,
        (src, dst): (vk::PipelineStageFlags, vk::PipelineStageFlags),
        memory: &[vk::MemoryBarrier<'_>],
        images: &[vk::ImageMemoryBarrier<'_>],
    ) {
        let flags = vk::DependencyFlags::empty();
        // SAFETY: cmd is recording; the barriers name live images.
        unsafe {
            self.device
                .cmd_pipeline_barrier(cmd, src, dst, flags, memory, &[], images)
        };
    }

    fn messages(&self) -> Vec<String> {
        self.messages.lock().expect("log").clone()
    }

    /// Destroys the device and instance; returns what the layer reported, the device's
    /// destruction (leaked objects) included.
    fn destroy(mut self) -> Vec<String> {
        drop(self.allocator.take().map(|a| {
            Arc::try_unwrap(a)
                .unwrap_or_else(|_| panic!("sgcloth still holds the allocator"))
                .into_inner()
                .expect("allocator")
        }));
        // SAFETY: nothing of the device is in use or alive any more (checked by the layer).
        unsafe {
            self.device.destroy_command_pool(self.pool, None);
            self.device.destroy_device(None);
            let messages = self.messages();
            self.debug
                .destroy_debug_utils_messenger(self.messenger, None);
            self.instance.destroy_instance(None);
            messages
        }
    }
}

/// An image of the application: 2D RGBA32F with storage and transfer usage, and its view.
struct AppImage {
    image: vk::Image,
    view: vk::ImageView,
    memory: Option<Allocation>,
}

impl AppImage {
    fn new(app: &App, name: &str, w: u32, h: u32) -> AppImage {
        // SAFETY: valid device and create infos; the memory is bound before the view.
        unsafe {
            let info = vk::ImageCreateInfo::default()
                .image_type(vk::ImageType::TYPE_2D)
                .format(FORMAT)
                .extent(vk::Extent3D {
                    width: w,
                    height: h,
                    depth: 1,
                })
                .mip_levels(1)
                .array_layers(1)
                .samples(vk::SampleCountFlags::TYPE_1)
                .tiling(vk::ImageTiling::OPTIMAL)
                .usage(
                    vk::ImageUsageFlags::STORAGE
                        | vk::ImageUsageFlags::TRANSFER_DST
                        | vk::ImageUsageFlags::TRANSFER_SRC,
                );
            let image = app.device.create_image(&info, None).expect("image");
            let memory = app.allocate(name, app.device.get_image_memory_requirements(image), false);
            app.device
                .bind_image_memory(image, memory.memory(), memory.offset())
                .expect("bind");
            let view = app
                .device
                .create_image_view(
                    &vk::ImageViewCreateInfo::default()
                        .image(image)
                        .view_type(vk::ImageViewType::TYPE_2D)
                        .format(FORMAT)
                        .subresource_range(COLOR),
                    None,
                )
                .expect("view");
            AppImage {
                image,
                view,
                memory: Some(memory),
            }
        }
    }

    fn destroy(mut self, app: &App) {
        // SAFETY: no pending work uses the image.
        unsafe {
            app.device.destroy_image_view(self.view, None);
            app.device.destroy_image(self.image, None);
        }
        app.free(self.memory.take().expect("memory"));
    }
}

/// A host-visible buffer of the application.
struct AppBuffer {
    buffer: vk::Buffer,
    memory: Option<Allocation>,
}

impl AppBuffer {
    fn new(app: &App, name: &str, bytes: u64, usage: vk::BufferUsageFlags) -> AppBuffer {
        // SAFETY: valid device and create info.
        unsafe {
            let buffer = app
                .device
                .create_buffer(
                    &vk::BufferCreateInfo::default().size(bytes).usage(usage),
                    None,
                )
                .expect("buffer");
            let memory = app.allocate(
                name,
                app.device.get_buffer_memory_requirements(buffer),
                true,
            );
            app.device
                .bind_buffer_memory(buffer, memory.memory(), memory.offset())
                .expect("bind");
            AppBuffer {
                buffer,
                memory: Some(memory),
            }
        }
    }

    fn bytes(&mut self) -> &mut [u8] {
        self.memory
            .as_mut()
            .and_then(|m| m.mapped_slice_mut())
            .expect("mapped")
    }

    fn destroy(mut self, app: &App) {
        // SAFETY: no pending work uses the buffer.
        unsafe { app.device.destroy_buffer(self.buffer, None) };
        app.free(self.memory.take().expect("memory"));
    }
}

const COLOR: vk::ImageSubresourceRange = vk::ImageSubresourceRange {
    aspect_mask: vk::ImageAspectFlags::COLOR,
    base_mip_level: 0,
    level_count: 1,
    base_array_layer: 0,
    layer_count: 1,
};

fn image_barrier<'a>(
    image: vk::Image,
    (old, new): (vk::ImageLayout, vk::ImageLayout),
    (src, dst): (vk::AccessFlags, vk::AccessFlags),
) -> vk::ImageMemoryBarrier<'a> {
    vk::ImageMemoryBarrier::default()
        .image(image)
        .old_layout(old)
        .new_layout(new)
        .src_access_mask(src)
        .dst_access_mask(dst)
        .src_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
        .dst_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
        .subresource_range(COLOR)
}

fn copy_region(w: u32, h: u32) -> vk::BufferImageCopy {
    vk::BufferImageCopy::default()
        .image_subresource(vk::ImageSubresourceLayers {
            aspect_mask: vk::ImageAspectFlags::COLOR,
            mip_level: 0,
            base_array_layer: 0,
            layer_count: 1,
        })
        .image_extent(vk::Extent3D {
            width: w,
            height: h,
            depth: 1,
        })
}

/// A sphere seen from +z with a ring of background around it: the application's G-buffer.
fn sphere_texels(w: u32, h: u32) -> Vec<GpuGBufferTexel> {
    let mut texels = Vec::new();
    for j in 0..h {
        for i in 0..w {
            let x = 2.0 * (i as f32 + 0.5) / w as f32 - 1.0;
            let y = 1.0 - 2.0 * (j as f32 + 0.5) / h as f32;
            let r2 = x * x + y * y;
            texels.push(if r2 < 0.81 {
                let n = [x, y, (1.0 - r2).sqrt()];
                GpuGBufferTexel {
                    normal_coverage: [n[0], n[1], n[2], 1.0],
                    tangent: [n[2], 0.0, -n[0], 0.0],
                    view: [0.0, 0.0, 1.0, 3.0],
                    albedo: [0.0; 4],
                }
            } else {
                GpuGBufferTexel {
                    view: [0.3 * x, 0.3 * y, 1.0, 0.0],
                    albedo: [0.0; 4],
                    ..GpuGBufferTexel::default()
                }
            });
        }
    }
    texels
}

fn lobes() -> Vec<Lobe> {
    vec![
        Lobe {
            axis: common::unit([0.3, 0.8, 0.5]),
            sharpness: 40.0,
            amplitude: [3.0, 2.5, 2.0],
            source: false,
        },
        Lobe {
            axis: common::unit([-0.6, 0.2, 0.7]),
            sharpness: 2.0,
            amplitude: [0.4, 0.5, 0.7],
            source: false,
        },
    ]
}

/// Shades `texels` with `fabric` through the application's device `frames` times and
/// returns the image read back after each frame.
fn shade_in_app(
    app: &App,
    share_allocator: bool,
    fabric: &Fabric,
    (w, h): (u32, u32),
    texels: &[GpuGBufferTexel],
    frames: usize,
) -> Vec<Vec<[f32; 4]>> {
    let bytes = w as u64 * h as u64 * 16;
    let inputs: Vec<AppImage> = ["normal", "tangent", "view"]
        .iter()
        .map(|n| AppImage::new(app, n, w, h))
        .collect();
    let output = AppImage::new(app, "radiance", w, h);
    let mut staging: Vec<AppBuffer> = (0..3)
        .map(|_| AppBuffer::new(app, "staging", bytes, vk::BufferUsageFlags::TRANSFER_SRC))
        .collect();
    for (k, buffer) in staging.iter_mut().enumerate() {
        let field: Vec<[f32; 4]> = texels
            .iter()
            .map(|t| [t.normal_coverage, t.tangent, t.view][k])
            .collect();
        buffer.bytes()[..bytes as usize].copy_from_slice(bytemuck::cast_slice(&field));
    }
    let mut readback = AppBuffer::new(app, "readback", bytes, vk::BufferUsageFlags::TRANSFER_DST);
    // The application's upload: its own copies, then GENERAL for compute reads and writes.
    app.run(|cmd| {
        // SAFETY: cmd is recording; every object is alive.
        unsafe {
            let to_dst: Vec<_> = inputs
                .iter()
                .map(|i| {
                    image_barrier(
                        i.image,
                        (
                            vk::ImageLayout::UNDEFINED,
                            vk::ImageLayout::TRANSFER_DST_OPTIMAL,
                        ),
                        (vk::AccessFlags::empty(), vk::AccessFlags::TRANSFER_WRITE),
                    )
                })
                .collect();
            app.barrier(
                cmd,
                (
                    vk::PipelineStageFlags::TOP_OF_PIPE,
                    vk::PipelineStageFlags::TRANSFER,
                ),
                &[],
                &to_dst,
            );
            for (i, s) in inputs.iter().zip(&staging) {
                app.device.cmd_copy_buffer_to_image(
                    cmd,
                    s.buffer,
                    i.image,
                    vk::ImageLayout::TRANSFER_DST_OPTIMAL,
                    &[copy_region(w, h)],
                );
            }
            let mut to_general: Vec<_> = inputs
                .iter()
                .map(|i| {
                    image_barrier(
                        i.image,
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
            to_general.push(image_barrier(
                output.image,
                (vk::ImageLayout::UNDEFINED, vk::ImageLayout::GENERAL),
                (vk::AccessFlags::empty(), vk::AccessFlags::SHADER_WRITE),
            ));
            app.barrier(
                cmd,
                (
                    vk::PipelineStageFlags::TRANSFER,
                    vk::PipelineStageFlags::COMPUTE_SHADER,
                ),
                &[],
                &to_general,
            );
        }
    });
    let ctx = Context::from_external(app.external(share_allocator)).expect("context");
    let settings = ShadingSettings {
        lobes: LobeSource::Given(lobes()),
        ..ShadingSettings::new(w, h, fabric.clone())
    };
    let env = EnvMap::constant(8, 4, [0.0; 3]);
    let shading = ClothShading::new(&ctx, &env, &settings).expect("shading");
    let target = shading
        .target(
            &GBufferImages {
                normal_coverage: inputs[0].view,
                tangent: inputs[1].view,
                view: inputs[2].view,
            },
            output.view,
        )
        .expect("target");
    let mut images = Vec::new();
    for _ in 0..frames {
        app.run(|cmd| {
            shading.record(cmd, &target).expect("record");
            let (compute, transfer) = (
                vk::PipelineStageFlags::COMPUTE_SHADER,
                vk::PipelineStageFlags::TRANSFER,
            );
            let (general, src) = (
                vk::ImageLayout::GENERAL,
                vk::ImageLayout::TRANSFER_SRC_OPTIMAL,
            );
            let (write, read) = (
                vk::AccessFlags::SHADER_WRITE,
                vk::AccessFlags::TRANSFER_READ,
            );
            let to_src = [image_barrier(output.image, (general, src), (write, read))];
            app.barrier(cmd, (compute, transfer), &[], &to_src);
            // SAFETY: cmd is recording; every object is alive.
            unsafe {
                app.device.cmd_copy_image_to_buffer(
                    cmd,
                    output.image,
                    src,
                    readback.buffer,
                    &[copy_region(w, h)],
                )
            };
            // Back to GENERAL for the next frame's writes; the host reads the copy.
            let host = [vk::MemoryBarrier::default()
                .src_access_mask(vk::AccessFlags::TRANSFER_WRITE)
                .dst_access_mask(vk::AccessFlags::HOST_READ)];
            let back = [image_barrier(output.image, (src, general), (read, write))];
            app.barrier(
                cmd,
                (transfer, compute | vk::PipelineStageFlags::HOST),
                &host,
                &back,
            );
        });
        let pixels: &[[f32; 4]] = bytemuck::cast_slice(&readback.bytes()[..bytes as usize]);
        images.push(pixels.to_vec());
    }
    // sgcloth's objects first, then the application's.
    drop(target);
    drop(shading);
    drop(ctx);
    for i in inputs {
        i.destroy(app);
    }
    output.destroy(app);
    for s in staging {
        s.destroy(app);
    }
    readback.destroy(app);
    images
}

#[test]
fn shading_recorded_into_the_applications_command_buffer_equals_render() {
    let (w, h) = (24, 20);
    let texels = sphere_texels(w, h);
    let fabrics = [
        Fabric::from(Scattering::satin_charmeuse()),
        Fabric::preset("sadeghi-velvet").expect("preset"),
    ];
    let app = App::new();
    for (k, fabric) in fabrics.iter().enumerate() {
        // The application's allocator for the first fabric, sgcloth's own for the second.
        let images = shade_in_app(&app, k == 0, fabric, (w, h), &texels, 2);
        let expected = common::with_gpu(|ctx| {
            let settings = SceneSettings::single(
                w,
                h,
                GBufferInput::Texels(texels.clone()),
                fabric.clone(),
                LobeSource::Given(lobes()),
                ShadeConfig::default(),
            );
            render(ctx, &EnvMap::constant(8, 4, [0.0; 3]), &settings)
                .expect("render")
                .rgba
        });
        let brightest = expected
            .iter()
            .map(|p| p[0].max(p[1]).max(p[2]))
            .fold(0.0f32, f32::max);
        assert!(brightest > 0.0, "fabric {k}: nothing lit");
        for (frame, image) in images.iter().enumerate() {
            let worst = image
                .iter()
                .zip(&expected)
                .flat_map(|(a, b)| a.iter().zip(b).map(|(x, y)| (x - y).abs()))
                .fold(0.0f32, f32::max);
            println!("fabric {k}, frame {frame}: largest difference from render {worst:e}");
            assert!(
                worst <= 1e-6 * brightest,
                "fabric {k}, frame {frame}: differs from render by {worst} (brightest {brightest})"
            );
        }
        let covered = expected.iter().filter(|p| p[3] > 0.0).count();
        assert!(covered > (w * h / 3) as usize, "{covered} covered pixels");
    }
    let live = app.messages();
    assert!(live.is_empty(), "validation while shading: {live:#?}");
    let all = app.destroy();
    assert!(all.is_empty(), "validation at teardown: {all:#?}");
}

#[test]
fn a_device_sgcloth_cannot_use_is_refused_by_name() {
    let app = App::new();
    let mut external = app.external(true);
    external.queue_family = 99;
    let e = Context::from_external(external).err().expect("refused");
    assert!(e.to_string().contains("queue family 99"), "{e}");
    let all = app.destroy();
    assert!(all.is_empty(), "validation: {all:#?}");
}
