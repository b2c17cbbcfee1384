//! Instance, device, queue, allocator and validation.

use std::ffi::{c_void, CStr, CString};
use std::mem::ManuallyDrop;
use std::sync::{Arc, Mutex};

use ash::vk;
use gpu_allocator::vulkan::{Allocator, AllocatorCreateDesc};

use crate::error::{Error, Result};

/// How to create a [`Context`].
#[derive(Clone, Debug, Default)]
pub struct ContextOptions {
    /// Substring of the device name to pick (case-insensitive); `None` picks the first
    /// Vulkan 1.2+ device with a compute queue, preferring discrete GPUs.
    pub device: Option<String>,
    /// Enable the Khronos validation layer (with synchronisation validation) and collect its
    /// messages; see [`validation_messages`].
    pub validation: bool,
    /// Also print each validation message to stderr as it arrives (the command line's
    /// choice; the library only collects them).
    pub print_validation: bool,
    /// Collect the layer's informational messages too, not only warnings and errors.
    pub verbose_validation: bool,
}

impl ContextOptions {
    /// Validation on when `SGCLOTH_VALIDATION=1`, or in debug builds unless
    /// `SGCLOTH_VALIDATION=0`, its messages printed, informational ones too with
    /// `SGCLOTH_VALIDATION_VERBOSE` set (the command line's options: only this constructor
    /// reads the environment).
    pub fn from_env(device: Option<String>) -> Self {
        let validation = match std::env::var("SGCLOTH_VALIDATION").as_deref() {
            Ok("1") => true,
            Ok("0") => false,
            _ => cfg!(debug_assertions),
        };
        ContextOptions {
            device,
            validation,
            print_validation: true,
            verbose_validation: std::env::var_os("SGCLOTH_VALIDATION_VERBOSE").is_some(),
        }
    }
}

/// Every message the validation layer reported in this process (warnings and errors), from
/// every context. Kept process-wide so that reports made while a device is destroyed (leaked
/// objects) are seen after the context is gone.
static VALIDATION_LOG: Mutex<Vec<String>> = Mutex::new(Vec::new());

/// All validation messages reported so far in this process, by every context.
pub fn validation_messages() -> Vec<String> {
    VALIDATION_LOG.lock().map(|m| m.clone()).unwrap_or_default()
}

/// The validation messages of one context: shared with its debug messengers (their user data
/// is the address of the shared lines and echo flag, which never move), so it outlives the
/// context and holds what the layer reports while the device and instance are destroyed (leaked objects).
/// Contexts running side by side in one process (tests on several threads) each see only their
/// own messages here.
#[derive(Clone, Debug, Default)]
pub struct ValidationLog(Arc<LogInner>);

/// A log's lines and whether they are echoed to stderr.
#[derive(Debug, Default)]
struct LogInner {
    lines: Mutex<Vec<String>>,
    print: bool,
}

impl ValidationLog {
    /// The messages so far.
    pub fn messages(&self) -> Vec<String> {
        match self.0.lines.lock() {
            Ok(m) => m.clone(),
            Err(poisoned) => poisoned.into_inner().clone(),
        }
    }

    /// A log that echoes its lines to stderr when `print` is set.
    fn new(print: bool) -> Self {
        ValidationLog(Arc::new(LogInner {
            lines: Mutex::new(Vec::new()),
            print,
        }))
    }

    /// The address the messengers get as user data.
    fn user_data(&self) -> *mut c_void {
        Arc::as_ptr(&self.0) as *mut c_void
    }
}

/// Appends to the log at `user` (see [`ValidationLog::user_data`]).
///
/// # Safety
/// `user` is null or the user data of a live [`ValidationLog`].
unsafe fn push_to_log(user: *mut c_void, line: String) {
    if user.is_null() {
        return;
    }
    // SAFETY: per the contract, `user` points to the `LogInner` inside a live log's `Arc`.
    let log = unsafe { &*(user as *const LogInner) };
    if log.print {
        eprintln!("validation: {line}");
    }
    match log.lines.lock() {
        Ok(mut m) => m.push(line),
        Err(poisoned) => poisoned.into_inner().push(line),
    }
}

/// Device memory held through the allocator, in bytes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct MemoryUsage {
    /// In live buffers and images now.
    pub allocated: u64,
    /// In device-memory blocks now (what the device has given out).
    pub reserved: u64,
    /// Most ever reserved since the context was created.
    pub peak_reserved: u64,
}

/// Where a context's memory comes from.
enum Memory {
    /// Its own allocator, dropped before the device.
    Own(Box<ManuallyDrop<Mutex<Allocator>>>),
    /// An embedding application's, shared with it.
    Shared(Arc<Mutex<Allocator>>),
}

impl Memory {
    fn lock(&self) -> std::sync::MutexGuard<'_, Allocator> {
        let m: &Mutex<Allocator> = match self {
            Memory::Own(m) => m,
            Memory::Shared(m) => m,
        };
        match m.lock() {
            Ok(g) => g,
            Err(poisoned) => poisoned.into_inner(),
        }
    }
}

/// A Vulkan device an embedding application created and keeps ([`Context::from_external`]):
/// sgcloth destroys none of it.
pub struct ExternalDevice {
    /// The loader the instance was created with.
    pub entry: ash::Entry,
    /// The application's instance (Vulkan 1.2 or later).
    pub instance: ash::Instance,
    /// The physical device of `device`.
    pub physical_device: vk::PhysicalDevice,
    /// The application's logical device.
    pub device: ash::Device,
    /// A queue family of `device` with compute, and timestamps for `bench`-style timing.
    pub queue_family: u32,
    /// A queue of that family: sgcloth submits to it only while it builds what does not
    /// change between frames (the azimuthal table, the fit) and in [`crate::render::Renderer`]
    /// frames; what an application records with [`crate::embed`] it submits itself.
    pub queue: vk::Queue,
    /// The application's allocator for `device`, shared; `None`: sgcloth creates its own on
    /// `device`.
    pub allocator: Option<Arc<Mutex<Allocator>>>,
}

/// The Vulkan context every pass runs on. Shared by `Arc`; resources keep it alive.
pub struct Context {
    _entry: ash::Entry,
    /// The instance.
    pub instance: ash::Instance,
    /// The chosen physical device.
    pub physical_device: vk::PhysicalDevice,
    /// The logical device.
    pub device: ash::Device,
    /// The compute queue.
    pub queue: vk::Queue,
    /// Its family index.
    pub queue_family: u32,
    /// Pool for command buffers on `queue`.
    pub command_pool: vk::CommandPool,
    /// Device properties (name, limits, timestamp period).
    pub properties: vk::PhysicalDeviceProperties,
    /// Driver name and info, for reports.
    pub driver: String,
    allocator: Memory,
    memory_peak: std::sync::atomic::AtomicU64,
    /// Whether the context created the instance and device (and destroys them when dropped).
    owns_device: bool,
    debug_instance: Option<ash::ext::debug_utils::Instance>,
    debug_device: Option<ash::ext::debug_utils::Device>,
    messenger: vk::DebugUtilsMessengerEXT,
    validation: bool,
    /// Its shared part is the messengers' user data; dropped after the instance (fields drop
    /// after `Drop::drop`).
    validation_log: ValidationLog,
}

unsafe extern "system" fn debug_callback(
    severity: vk::DebugUtilsMessageSeverityFlagsEXT,
    _types: vk::DebugUtilsMessageTypeFlagsEXT,
    data: *const vk::DebugUtilsMessengerCallbackDataEXT<'_>,
    user: *mut c_void,
) -> vk::Bool32 {
    if data.is_null() {
        return vk::FALSE;
    }
    // SAFETY: the loader passes valid callback data.
    let msg = unsafe { (*data).message_as_c_str() }
        .map(|m| m.to_string_lossy().into_owned())
        .unwrap_or_default();
    let line = format!("[{severity:?}] {msg}");
    // SAFETY: the user data is the log of the context whose instance reports, and the
    // context keeps the log alive until after its instance is destroyed.
    unsafe { push_to_log(user, line.clone()) };
    if let Ok(mut m) = VALIDATION_LOG.lock() {
        m.push(line);
    }
    vk::FALSE
}

impl Context {
    /// Creates the context: loads Vulkan, picks a device, creates the queue and allocator.
    pub fn new(options: &ContextOptions) -> Result<Arc<Self>> {
        // SAFETY: loading the Vulkan loader library; failure is reported as an error.
        let entry = unsafe { ash::Entry::load() }.map_err(|e| {
            Error::Vulkan(format!(
                "cannot load the Vulkan loader ({e}); install libvulkan1 and a driver \
                 (mesa-vulkan-drivers for lavapipe)"
            ))
        })?;
        let validation_layer = c"VK_LAYER_KHRONOS_validation";
        let mut layers: Vec<*const i8> = Vec::new();
        let mut extensions: Vec<*const i8> = Vec::new();
        if options.validation {
            // SAFETY: plain enumeration.
            let available = unsafe { entry.enumerate_instance_layer_properties() }?;
            let has = available
                .iter()
                .any(|l| l.layer_name_as_c_str().ok() == Some(validation_layer));
            if !has {
                return Err(Error::Vulkan(
                    "validation requested but VK_LAYER_KHRONOS_validation is not installed \
                     (package vulkan-validationlayers)"
                        .into(),
                ));
            }
            layers.push(validation_layer.as_ptr());
        }
        // SAFETY: plain enumeration.
        let instance_exts = unsafe { entry.enumerate_instance_extension_properties(None) }?;
        let has_debug_utils = instance_exts
            .iter()
            .any(|e| e.extension_name_as_c_str().ok() == Some(ash::ext::debug_utils::NAME));
        if has_debug_utils {
            extensions.push(ash::ext::debug_utils::NAME.as_ptr());
        }
        let app_name = c"sgcloth";
        let app_info = vk::ApplicationInfo::default()
            .application_name(app_name)
            .engine_name(app_name)
            .api_version(vk::API_VERSION_1_2);
        let enabled_validation = [vk::ValidationFeatureEnableEXT::SYNCHRONIZATION_VALIDATION];
        let mut validation_features =
            vk::ValidationFeaturesEXT::default().enabled_validation_features(&enabled_validation);
        let mut severity = vk::DebugUtilsMessageSeverityFlagsEXT::ERROR
            | vk::DebugUtilsMessageSeverityFlagsEXT::WARNING;
        if options.verbose_validation {
            severity |= vk::DebugUtilsMessageSeverityFlagsEXT::INFO;
        }
        let message_types = vk::DebugUtilsMessageTypeFlagsEXT::GENERAL
            | vk::DebugUtilsMessageTypeFlagsEXT::VALIDATION
            | vk::DebugUtilsMessageTypeFlagsEXT::PERFORMANCE;
        let validation_log = ValidationLog::new(options.print_validation);
        let log_ptr = validation_log.user_data();
        let mut messenger_info = vk::DebugUtilsMessengerCreateInfoEXT::default()
            .message_severity(severity)
            .message_type(message_types)
            .pfn_user_callback(Some(debug_callback))
            .user_data(log_ptr);
        let mut create_info = vk::InstanceCreateInfo::default()
            .application_info(&app_info)
            .enabled_layer_names(&layers)
            .enabled_extension_names(&extensions);
        if options.validation && has_debug_utils {
            create_info = create_info
                .push_next(&mut validation_features)
                .push_next(&mut messenger_info);
        }
        // SAFETY: the create info and everything it points to live through the call.
        let instance = unsafe { entry.create_instance(&create_info, None) }
            .map_err(|e| Error::Vulkan(format!("vkCreateInstance failed: {e:?}")))?;

        let (debug_instance, messenger) = if has_debug_utils && options.validation {
            let di = ash::ext::debug_utils::Instance::new(&entry, &instance);
            // A fresh create info: the one chained into the instance carries a pNext.
            let info = vk::DebugUtilsMessengerCreateInfoEXT::default()
                .message_severity(severity)
                .message_type(message_types)
                .pfn_user_callback(Some(debug_callback))
                .user_data(log_ptr);
            // SAFETY: valid instance and create info.
            match unsafe { di.create_debug_utils_messenger(&info, None) } {
                Ok(m) => (Some(di), m),
                Err(e) => {
                    // SAFETY: nothing else was created from the instance.
                    unsafe { instance.destroy_instance(None) };
                    return Err(Error::Vulkan(format!("debug messenger: {e:?}")));
                }
            }
        } else if has_debug_utils {
            (
                Some(ash::ext::debug_utils::Instance::new(&entry, &instance)),
                vk::DebugUtilsMessengerEXT::null(),
            )
        } else {
            (None, vk::DebugUtilsMessengerEXT::null())
        };

        let picked = Self::pick_device(&instance, options.device.as_deref());
        let (physical_device, queue_family) = match picked {
            Ok(p) => p,
            Err(e) => {
                // SAFETY: tear down what was created, in reverse order.
                unsafe {
                    destroy_instance(&instance, debug_instance.as_ref(), messenger);
                }
                return Err(e);
            }
        };
        let priorities = [1.0f32];
        let queue_info = [vk::DeviceQueueCreateInfo::default()
            .queue_family_index(queue_family)
            .queue_priorities(&priorities)];
        let device_info = vk::DeviceCreateInfo::default().queue_create_infos(&queue_info);
        // SAFETY: valid physical device and create info.
        let device = match unsafe { instance.create_device(physical_device, &device_info, None) } {
            Ok(d) => d,
            Err(e) => {
                // SAFETY: reverse-order teardown of what exists.
                unsafe {
                    destroy_instance(&instance, debug_instance.as_ref(), messenger);
                }
                return Err(Error::Vulkan(format!("vkCreateDevice failed: {e:?}")));
            }
        };
        // SAFETY: the queue family was requested with one queue.
        let queue = unsafe { device.get_device_queue(queue_family, 0) };
        // The pool and allocator as for an application's device, then what this context
        // owns besides: the device, the instance and their validation.
        let on_device = Self::on_device(ExternalDevice {
            entry,
            instance: instance.clone(),
            physical_device,
            device: device.clone(),
            queue_family,
            queue,
            allocator: None,
        });
        let mut ctx = match on_device {
            Ok(c) => c,
            Err(e) => {
                // SAFETY: reverse-order teardown of what exists.
                unsafe {
                    device.destroy_device(None);
                    destroy_instance(&instance, debug_instance.as_ref(), messenger);
                }
                return Err(e);
            }
        };
        ctx.debug_device = debug_instance
            .as_ref()
            .map(|_| ash::ext::debug_utils::Device::new(&instance, &device));
        ctx.debug_instance = debug_instance;
        ctx.messenger = messenger;
        ctx.validation = options.validation;
        ctx.validation_log = validation_log;
        ctx.owns_device = true;
        ctx.name(ctx.queue, "compute queue");
        ctx.name(ctx.command_pool, "command pool");
        Ok(Arc::new(ctx))
    }

    /// A context on an embedding application's device ([`ExternalDevice`]): it owns none of
    /// the instance, device, queue or (when given) allocator, and destroys none of them; it
    /// creates a command pool of its own on `queue_family` (and an allocator when none is
    /// given). No validation layer or debug messenger of its own: the application's
    /// instance reports to the application. Errors when the device is older than Vulkan 1.2
    /// or the family has no compute queue.
    pub fn from_external(external: ExternalDevice) -> Result<Arc<Self>> {
        Self::on_device(external).map(Arc::new)
    }

    /// A context that owns nothing of `external` but its own command pool (and allocator
    /// when none is given), after checking the device's version and the family.
    fn on_device(external: ExternalDevice) -> Result<Self> {
        let ExternalDevice {
            entry,
            instance,
            physical_device,
            device,
            queue_family,
            queue,
            allocator,
        } = external;
        // SAFETY: the application's valid physical device.
        let properties = unsafe { instance.get_physical_device_properties(physical_device) };
        if properties.api_version < vk::API_VERSION_1_2 {
            return Err(Error::Vulkan(format!(
                "the application's device supports Vulkan {}.{}; sgcloth needs 1.2",
                vk::api_version_major(properties.api_version),
                vk::api_version_minor(properties.api_version)
            )));
        }
        // SAFETY: as above.
        let families =
            unsafe { instance.get_physical_device_queue_family_properties(physical_device) };
        let compute = families
            .get(queue_family as usize)
            .is_some_and(|f| f.queue_flags.contains(vk::QueueFlags::COMPUTE));
        if !compute {
            return Err(Error::Vulkan(format!(
                "queue family {queue_family} of the application's device has no compute queue \
                 ({} families)",
                families.len()
            )));
        }
        let driver = Self::driver_name(&instance, physical_device);
        let pool_info = vk::CommandPoolCreateInfo::default()
            .queue_family_index(queue_family)
            .flags(vk::CommandPoolCreateFlags::RESET_COMMAND_BUFFER);
        // SAFETY: the application's valid device.
        let command_pool = unsafe { device.create_command_pool(&pool_info, None) }?;
        let memory = match allocator {
            Some(shared) => Memory::Shared(shared),
            None => match own_allocator(&instance, &device, physical_device) {
                Ok(a) => Memory::Own(Box::new(ManuallyDrop::new(Mutex::new(a)))),
                Err(e) => {
                    // SAFETY: the pool is unused.
                    unsafe { device.destroy_command_pool(command_pool, None) };
                    return Err(e);
                }
            },
        };
        Ok(Context {
            _entry: entry,
            instance,
            physical_device,
            device,
            queue,
            queue_family,
            command_pool,
            properties,
            driver,
            allocator: memory,
            memory_peak: std::sync::atomic::AtomicU64::new(0),
            owns_device: false,
            debug_instance: None,
            debug_device: None,
            messenger: vk::DebugUtilsMessengerEXT::null(),
            validation: false,
            validation_log: ValidationLog::new(false),
        })
    }

    /// The driver's name and info, for reports.
    fn driver_name(instance: &ash::Instance, physical_device: vk::PhysicalDevice) -> String {
        let mut driver_props = vk::PhysicalDeviceDriverProperties::default();
        let mut props2 = vk::PhysicalDeviceProperties2::default().push_next(&mut driver_props);
        // SAFETY: valid physical device; Vulkan 1.2 guarantees the driver properties struct.
        unsafe { instance.get_physical_device_properties2(physical_device, &mut props2) };
        format!(
            "{} {}",
            driver_props
                .driver_name_as_c_str()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default(),
            driver_props
                .driver_info_as_c_str()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default()
        )
    }

    fn pick_device(
        instance: &ash::Instance,
        wanted: Option<&str>,
    ) -> Result<(vk::PhysicalDevice, u32)> {
        // SAFETY: plain enumeration.
        let devices = unsafe { instance.enumerate_physical_devices() }?;
        let mut candidates = Vec::new();
        let mut names = Vec::new();
        for pd in devices {
            // SAFETY: valid physical device from enumeration.
            let props = unsafe { instance.get_physical_device_properties(pd) };
            let name = props
                .device_name_as_c_str()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default();
            names.push(name.clone());
            if props.api_version < vk::API_VERSION_1_2 {
                continue;
            }
            // SAFETY: valid physical device.
            let families = unsafe { instance.get_physical_device_queue_family_properties(pd) };
            let Some(family) = families.iter().position(|f| {
                f.queue_flags.contains(vk::QueueFlags::COMPUTE) && f.timestamp_valid_bits > 0
            }) else {
                continue;
            };
            if let Some(w) = wanted {
                if !name.to_lowercase().contains(&w.to_lowercase()) {
                    continue;
                }
            }
            let rank = match props.device_type {
                vk::PhysicalDeviceType::DISCRETE_GPU => 0,
                vk::PhysicalDeviceType::INTEGRATED_GPU => 1,
                vk::PhysicalDeviceType::VIRTUAL_GPU => 2,
                vk::PhysicalDeviceType::CPU => 3,
                _ => 4,
            };
            candidates.push((rank, pd, family as u32));
        }
        candidates.sort_by_key(|c| c.0);
        match candidates.first() {
            Some(&(_, pd, family)) => Ok((pd, family)),
            None => Err(Error::Vulkan(match wanted {
                Some(w) => format!(
                    "no Vulkan 1.2+ compute device matches --device {w:?}; devices present: [{}]",
                    names.join(", ")
                ),
                None => format!(
                    "no Vulkan 1.2+ device with a compute queue and timestamps; devices present: [{}] \
                     (install mesa-vulkan-drivers for lavapipe)",
                    names.join(", ")
                ),
            })),
        }
    }

    /// The device name.
    pub fn device_name(&self) -> String {
        self.properties
            .device_name_as_c_str()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default()
    }

    /// One line naming device, API version and driver.
    pub fn describe(&self) -> String {
        let v = self.properties.api_version;
        format!(
            "{} (Vulkan {}.{}.{}, driver {})",
            self.device_name(),
            vk::api_version_major(v),
            vk::api_version_minor(v),
            vk::api_version_patch(v),
            self.driver.trim()
        )
    }

    /// Gives a Vulkan object a debug name (no-op without debug utils).
    pub fn name<H: vk::Handle>(&self, handle: H, name: &str) {
        if let Some(dd) = &self.debug_device {
            let Ok(cname) = CString::new(name) else {
                return;
            };
            let info = vk::DebugUtilsObjectNameInfoEXT::default()
                .object_handle(handle)
                .object_name(&cname);
            // SAFETY: the handle belongs to this device.
            let _ = unsafe { dd.set_debug_utils_object_name(&info) };
        }
    }

    /// Opens a debug label region in a command buffer.
    pub fn begin_label(&self, cmd: vk::CommandBuffer, name: &str) {
        if let Some(dd) = &self.debug_device {
            let Ok(cname) = CString::new(name) else {
                return;
            };
            let label = vk::DebugUtilsLabelEXT::default().label_name(&cname);
            // SAFETY: cmd is recording.
            unsafe { dd.cmd_begin_debug_utils_label(cmd, &label) };
        }
    }

    /// Closes the innermost debug label region.
    pub fn end_label(&self, cmd: vk::CommandBuffer) {
        if let Some(dd) = &self.debug_device {
            // SAFETY: matched with begin_label.
            unsafe { dd.cmd_end_debug_utils_label(cmd) };
        }
    }

    /// Takes the allocator's current reservation into the peak; buffers and images call it
    /// after each allocation.
    pub fn note_memory(&self) {
        let reserved = self.allocator().generate_report().total_reserved_bytes;
        self.memory_peak
            .fetch_max(reserved, std::sync::atomic::Ordering::Relaxed);
    }

    /// Device memory of this context, in bytes.
    pub fn memory_usage(&self) -> MemoryUsage {
        let report = self.allocator().generate_report();
        MemoryUsage {
            allocated: report.total_allocated_bytes,
            reserved: report.total_reserved_bytes,
            peak_reserved: self
                .memory_peak
                .load(std::sync::atomic::Ordering::Relaxed)
                .max(report.total_reserved_bytes),
        }
    }

    /// Locks the memory allocator.
    pub fn allocator(&self) -> std::sync::MutexGuard<'_, Allocator> {
        self.allocator.lock()
    }

    /// This context's validation messages; the handle stays valid after the context is
    /// dropped, and then also holds what the layer reported during teardown.
    pub fn validation_log(&self) -> ValidationLog {
        self.validation_log.clone()
    }

    /// Whether the validation layer is on.
    pub fn validation_enabled(&self) -> bool {
        self.validation
    }

    /// Records commands into a fresh primary command buffer, submits them, and waits.
    /// Returns the host wall time from submit to fence signal, in seconds.
    pub fn submit_and_wait(
        &self,
        record: impl FnOnce(vk::CommandBuffer) -> Result<()>,
    ) -> Result<f64> {
        let info = vk::CommandBufferAllocateInfo::default()
            .command_pool(self.command_pool)
            .level(vk::CommandBufferLevel::PRIMARY)
            .command_buffer_count(1);
        // SAFETY: valid pool; the buffer is freed below on every path.
        let cmd = unsafe { self.device.allocate_command_buffers(&info) }?[0];
        self.name(cmd, "frame commands");
        let result = (|| {
            let begin = vk::CommandBufferBeginInfo::default()
                .flags(vk::CommandBufferUsageFlags::ONE_TIME_SUBMIT);
            // SAFETY: fresh command buffer.
            unsafe { self.device.begin_command_buffer(cmd, &begin) }?;
            record(cmd)?;
            // SAFETY: recording.
            unsafe { self.device.end_command_buffer(cmd) }?;
            // SAFETY: valid device.
            let fence = unsafe {
                self.device
                    .create_fence(&vk::FenceCreateInfo::default(), None)
            }?;
            self.name(fence, "frame fence");
            let cmds = [cmd];
            let submit = [vk::SubmitInfo::default().command_buffers(&cmds)];
            let start = std::time::Instant::now();
            // SAFETY: the command buffer is complete; the fence is unsignalled.
            let waited = unsafe {
                self.device
                    .queue_submit(self.queue, &submit, fence)
                    .and_then(|_| self.device.wait_for_fences(&[fence], true, u64::MAX))
            };
            let wall = start.elapsed().as_secs_f64();
            // SAFETY: the fence is no longer in use (waited, or the submit failed).
            unsafe {
                if waited.is_err() {
                    let _ = self.device.device_wait_idle();
                }
                self.device.destroy_fence(fence, None);
            }
            waited?;
            Ok(wall)
        })();
        // SAFETY: the command buffer is not pending (waited above or never submitted).
        unsafe { self.device.free_command_buffers(self.command_pool, &[cmd]) };
        result
    }

    /// Name of the Khronos validation layer, for messages.
    pub fn validation_layer_name() -> &'static CStr {
        c"VK_LAYER_KHRONOS_validation"
    }
}

/// An allocator of sgcloth's own on `device`.
fn own_allocator(
    instance: &ash::Instance,
    device: &ash::Device,
    physical_device: vk::PhysicalDevice,
) -> Result<Allocator> {
    Allocator::new(&AllocatorCreateDesc {
        instance: instance.clone(),
        device: device.clone(),
        physical_device,
        debug_settings: Default::default(),
        buffer_device_address: false,
        allocation_sizes: Default::default(),
    })
    .map_err(|e| Error::Vulkan(format!("gpu-allocator: {e}")))
}

/// Destroys the debug messenger (when there is one) and the instance.
///
/// # Safety
/// Nothing created from the instance is alive any more.
unsafe fn destroy_instance(
    instance: &ash::Instance,
    debug_instance: Option<&ash::ext::debug_utils::Instance>,
    messenger: vk::DebugUtilsMessengerEXT,
) {
    if let Some(di) = debug_instance {
        if messenger != vk::DebugUtilsMessengerEXT::null() {
            // SAFETY: the messenger was created from this instance (caller's contract).
            unsafe { di.destroy_debug_utils_messenger(messenger, None) };
        }
    }
    // SAFETY: the caller's contract.
    unsafe { instance.destroy_instance(None) };
}

impl Drop for Context {
    fn drop(&mut self) {
        if !self.owns_device {
            // The application's device: only the pool is ours. Its queue may be busy with
            // the application's own work; ours ran in the submissions sgcloth waited for, or
            // in command buffers the application must have seen complete before dropping
            // what they use (every resource holds an Arc on the context).
            // SAFETY: no command buffer of the pool is pending (the contract above).
            unsafe { self.device.destroy_command_pool(self.command_pool, None) };
            if let Memory::Own(a) = &mut self.allocator {
                // SAFETY: no allocation of it is alive (resources hold the context).
                unsafe { ManuallyDrop::drop(a) };
            }
            return;
        }
        // SAFETY: every resource holds an Arc on the context, so none is alive here; tear
        // down in reverse order of creation.
        unsafe {
            let _ = self.device.device_wait_idle();
            if let Memory::Own(a) = &mut self.allocator {
                ManuallyDrop::drop(a);
            }
            self.device.destroy_command_pool(self.command_pool, None);
            self.device.destroy_device(None);
            destroy_instance(&self.instance, self.debug_instance.as_ref(), self.messenger);
        }
    }
}
