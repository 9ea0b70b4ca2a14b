//! GPU context, offscreen targets with readback, and a window surface that
//! survives resizes and surface loss. The renderer draws into either.

use std::sync::mpsc;

use crate::error::RenderError;

/// Instance, adapter, device and queue.
pub struct Gpu {
    pub instance: wgpu::Instance,
    pub adapter: wgpu::Adapter,
    pub device: wgpu::Device,
    pub queue: wgpu::Queue,
}

impl Gpu {
    /// A device without a window (tests, screenshots, benchmarks). Backends
    /// follow `WGPU_BACKEND` etc.; on a machine without a GPU this is Mesa
    /// lavapipe (Vulkan) or llvmpipe (GL).
    #[cfg(not(target_family = "wasm"))]
    pub fn headless() -> Result<Gpu, RenderError> {
        let instance = wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env());
        Gpu::with_instance(instance, None)
    }

    /// A device that can present to `surface` (created from `instance`).
    /// Blocks until the adapter and the device are ready: not on the web,
    /// whose main thread may not block (there, [`request`](Self::request)).
    #[cfg(not(target_family = "wasm"))]
    pub fn with_instance(instance: wgpu::Instance, surface: Option<&wgpu::Surface<'_>>) -> Result<Gpu, RenderError> {
        pollster::block_on(Gpu::request(instance, surface))
    }

    /// A device that can present to `surface` (created from `instance`),
    /// when the browser (or the driver) has opened it. The limits asked for
    /// are wgpu's defaults where the adapter meets them, else WebGL2's (a
    /// WebGL2 adapter has no storage buffers: the renderer then keeps the
    /// skinning palettes in a texture, see [`PaletteStorage`](crate::PaletteStorage)).
    pub async fn request(instance: wgpu::Instance, surface: Option<&wgpu::Surface<'_>>) -> Result<Gpu, RenderError> {
        let adapter = instance
            .request_adapter(&wgpu::RequestAdapterOptions {
                power_preference: wgpu::PowerPreference::HighPerformance,
                force_fallback_adapter: false,
                compatible_surface: surface,
                ..Default::default()
            })
            .await?;
        let info = adapter.get_info();
        tracing::info!(adapter = %info.name, backend = ?info.backend, kind = ?info.device_type, "GPU adapter");
        let base = if wgpu::Limits::default().check_limits(&adapter.limits()) {
            wgpu::Limits::default()
        } else {
            tracing::info!("the adapter is below wgpu's default limits: asking for WebGL2's");
            wgpu::Limits::downlevel_webgl2_defaults()
        };
        let (device, queue) = adapter
            .request_device(&wgpu::DeviceDescriptor {
                label: Some("renderer"),
                required_limits: base.using_resolution(adapter.limits()),
                ..Default::default()
            })
            .await?;
        Ok(Gpu { instance, adapter, device, queue })
    }

    /// "name | backend | kind", e.g. `llvmpipe (LLVM 15.0.6, 256 bits) | Vulkan | Cpu`.
    pub fn adapter_summary(&self) -> String {
        let i = self.adapter.get_info();
        format!("{} | {:?} | {:?}", i.name, i.backend, i.device_type)
    }
}

/// A colour texture to render into and read back.
pub struct OffscreenTarget {
    pub texture: wgpu::Texture,
    pub view: wgpu::TextureView,
    pub width: u32,
    pub height: u32,
}

/// The format offscreen targets use (8-bit sRGB, like most window surfaces).
pub const OFFSCREEN_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8UnormSrgb;

impl OffscreenTarget {
    pub fn new(device: &wgpu::Device, width: u32, height: u32) -> OffscreenTarget {
        let texture = texture_2d(
            device,
            "offscreen colour",
            wgpu::Extent3d { width, height, depth_or_array_layers: 1 },
            OFFSCREEN_FORMAT,
            wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
        );
        let view = texture.create_view(&wgpu::TextureViewDescriptor::default());
        OffscreenTarget { texture, view, width, height }
    }

    /// Copies the texture to the CPU (waits for the GPU).
    pub fn read_rgba(&self, device: &wgpu::Device, queue: &wgpu::Queue) -> Result<image::RgbaImage, RenderError> {
        // Buffer rows must be padded to 256 bytes for texture-to-buffer copies.
        let unpadded = self.width * 4;
        let padded = unpadded.div_ceil(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT) * wgpu::COPY_BYTES_PER_ROW_ALIGNMENT;
        let buffer = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("readback"),
            size: padded as u64 * self.height as u64,
            usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
            mapped_at_creation: false,
        });
        let mut encoder = device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("readback") });
        encoder.copy_texture_to_buffer(
            wgpu::TexelCopyTextureInfo {
                texture: &self.texture,
                mip_level: 0,
                origin: wgpu::Origin3d::ZERO,
                aspect: wgpu::TextureAspect::All,
            },
            wgpu::TexelCopyBufferInfo {
                buffer: &buffer,
                layout: wgpu::TexelCopyBufferLayout {
                    offset: 0,
                    bytes_per_row: Some(padded),
                    rows_per_image: Some(self.height),
                },
            },
            wgpu::Extent3d { width: self.width, height: self.height, depth_or_array_layers: 1 },
        );
        queue.submit([encoder.finish()]);
        let slice = buffer.slice(..);
        let (tx, rx) = mpsc::channel();
        slice.map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        device.poll(wgpu::PollType::wait_indefinitely()).map_err(|e| RenderError::Readback(e.to_string()))?;
        rx.recv()
            .map_err(|e| RenderError::Readback(e.to_string()))?
            .map_err(|e| RenderError::Readback(e.to_string()))?;
        let data = slice.get_mapped_range().map_err(|e| RenderError::Readback(e.to_string()))?;
        let mut rgba = Vec::with_capacity((unpadded * self.height) as usize);
        for row in data.chunks_exact(padded as usize) {
            rgba.extend_from_slice(&row[..unpadded as usize]);
        }
        drop(data);
        buffer.unmap();
        image::RgbaImage::from_raw(self.width, self.height, rgba)
            .ok_or_else(|| RenderError::Readback("readback size mismatch".into()))
    }
}

/// What [`WindowSurface::acquire`] got.
pub enum Acquired {
    Frame(wgpu::SurfaceTexture),
    /// Nothing to draw this time (timeout, occluded, or just reconfigured).
    Skip,
    /// The surface is gone: create a new one from the window and call
    /// [`WindowSurface::replace`].
    Lost,
}

/// A configured window surface.
pub struct WindowSurface<'w> {
    pub surface: wgpu::Surface<'w>,
    pub config: wgpu::SurfaceConfiguration,
}

impl<'w> WindowSurface<'w> {
    /// Configures `surface` with an sRGB format if there is one; else (a
    /// WebGPU canvas: `rgba8unorm` or `bgra8unorm` only) the first format,
    /// drawn through views of its sRGB twin ([`WindowSurface::format`],
    /// [`WindowSurface::view`]), so the colours are the same everywhere.
    pub fn new(gpu: &Gpu, surface: wgpu::Surface<'w>, width: u32, height: u32) -> WindowSurface<'w> {
        let caps = surface.get_capabilities(&gpu.adapter);
        let format = caps.formats.iter().copied().find(|f| f.is_srgb()).unwrap_or(caps.formats[0]);
        let srgb = format.add_srgb_suffix();
        let view_formats = if srgb != format { vec![srgb] } else { vec![] };
        let config = wgpu::SurfaceConfiguration {
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT,
            format,
            width: width.max(1),
            height: height.max(1),
            present_mode: wgpu::PresentMode::AutoVsync,
            desired_maximum_frame_latency: 2,
            alpha_mode: caps.alpha_modes[0],
            view_formats,
            color_space: wgpu::SurfaceColorSpace::Auto,
        };
        surface.configure(&gpu.device, &config);
        WindowSurface { surface, config }
    }

    /// The format pipelines draw into: the surface's, or its sRGB view's.
    pub fn format(&self) -> wgpu::TextureFormat {
        self.config.view_formats.first().copied().unwrap_or(self.config.format)
    }

    /// A view of `frame` in [`format`](Self::format).
    pub fn view(&self, frame: &wgpu::SurfaceTexture) -> wgpu::TextureView {
        frame.texture.create_view(&wgpu::TextureViewDescriptor { format: Some(self.format()), ..Default::default() })
    }

    /// Reconfigures for a new window size; a zero size (minimised) is ignored.
    pub fn resize(&mut self, device: &wgpu::Device, width: u32, height: u32) -> bool {
        if width == 0 || height == 0 || (width == self.config.width && height == self.config.height) {
            return false;
        }
        self.config.width = width;
        self.config.height = height;
        self.surface.configure(device, &self.config);
        true
    }

    /// Swaps in a re-created surface after [`Acquired::Lost`].
    pub fn replace(&mut self, device: &wgpu::Device, surface: wgpu::Surface<'w>) {
        self.surface = surface;
        self.surface.configure(device, &self.config);
    }

    /// The next frame, reconfiguring when the surface went out of date.
    pub fn acquire(&mut self, device: &wgpu::Device) -> Acquired {
        match self.surface.get_current_texture() {
            wgpu::CurrentSurfaceTexture::Success(frame) => Acquired::Frame(frame),
            wgpu::CurrentSurfaceTexture::Suboptimal(frame) => {
                // Draw this one; the next acquire uses the new configuration.
                self.surface.configure(device, &self.config);
                Acquired::Frame(frame)
            }
            wgpu::CurrentSurfaceTexture::Outdated => {
                self.surface.configure(device, &self.config);
                Acquired::Skip
            }
            wgpu::CurrentSurfaceTexture::Timeout
            | wgpu::CurrentSurfaceTexture::Occluded
            | wgpu::CurrentSurfaceTexture::Validation => Acquired::Skip,
            wgpu::CurrentSurfaceTexture::Lost => Acquired::Lost,
        }
    }
}

/// A 2D texture (or array of `size.depth_or_array_layers` layers) of one mip
/// level and one sample, with no extra view formats: every texture here but
/// the multisampled render targets.
pub fn texture_2d(
    device: &wgpu::Device,
    label: &str,
    size: wgpu::Extent3d,
    format: wgpu::TextureFormat,
    usage: wgpu::TextureUsages,
) -> wgpu::Texture {
    device.create_texture(&wgpu::TextureDescriptor {
        label: Some(label),
        size,
        mip_level_count: 1,
        sample_count: 1,
        dimension: wgpu::TextureDimension::D2,
        format,
        usage,
        view_formats: &[],
    })
}
