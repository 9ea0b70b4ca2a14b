//! The render targets the scene is drawn into, rebuilt with the target's
//! size or the settings: the depth buffer, the multisampled colour, and
//! with a render scale below 1 the reduced-size scene that is scaled up
//! into the caller's view.

use crate::layouts::Layouts;
use crate::settings::RenderSettings;

pub(crate) const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;

/// The scene's render targets for one target size and settings.
pub(crate) struct Targets {
    /// The caller's target.
    pub width: u32,
    pub height: u32,
    /// The scene's (smaller with a render scale below 1).
    pub scene_width: u32,
    pub scene_height: u32,
    pub msaa_color: Option<wgpu::TextureView>,
    /// With a render scale below 1: the scene's colour texture and the
    /// bind group that samples it for the upscale into the target.
    pub scaled: Option<(wgpu::TextureView, wgpu::BindGroup)>,
    pub depth: wgpu::TextureView,
}

impl Targets {
    /// The depth and MSAA targets at the scene's size and, with a render scale
    /// below 1, the scene's own colour texture to scale up from.
    pub fn new(
        device: &wgpu::Device,
        layouts: &Layouts,
        upscale_sampler: &wgpu::Sampler,
        format: wgpu::TextureFormat,
        settings: &RenderSettings,
        width: u32,
        height: u32,
    ) -> Targets {
        let (scene_width, scene_height) = settings.scene_size(width, height);
        let size = wgpu::Extent3d { width: scene_width, height: scene_height, depth_or_array_layers: 1 };
        let raw = format.remove_srgb_suffix();
        let raw_formats = [raw];
        let texture = |label: &str, format: wgpu::TextureFormat, samples: u32, usage: wgpu::TextureUsages| {
            device.create_texture(&wgpu::TextureDescriptor {
                label: Some(label),
                size,
                mip_level_count: 1,
                sample_count: samples,
                dimension: wgpu::TextureDimension::D2,
                format,
                usage,
                view_formats: if raw != format && format.remove_srgb_suffix() == raw { &raw_formats } else { &[] },
            })
        };
        let make = |label: &str, format: wgpu::TextureFormat, samples: u32, usage: wgpu::TextureUsages| {
            texture(label, format, samples, usage).create_view(&wgpu::TextureViewDescriptor::default())
        };
        let samples = settings.msaa_samples;
        let attachment = wgpu::TextureUsages::RENDER_ATTACHMENT;
        let scaled = ((scene_width, scene_height) != (width, height)).then(|| {
            let scaled = texture("scaled scene", format, 1, attachment | wgpu::TextureUsages::TEXTURE_BINDING);
            let view = scaled.create_view(&wgpu::TextureViewDescriptor::default());
            // Sampled as raw bytes, decoded in the shader: a software sampler
            // filters 8-bit unorm texels far faster than sRGB ones.
            let raw_view = scaled.create_view(&wgpu::TextureViewDescriptor { format: Some(raw), ..Default::default() });
            let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("upscale"),
                layout: &layouts.upscale,
                entries: &[
                    wgpu::BindGroupEntry { binding: 0, resource: wgpu::BindingResource::TextureView(&raw_view) },
                    wgpu::BindGroupEntry { binding: 1, resource: wgpu::BindingResource::Sampler(upscale_sampler) },
                ],
            });
            (view, bind_group)
        });
        Targets {
            width,
            height,
            scene_width,
            scene_height,
            msaa_color: (samples > 1).then(|| make("msaa colour", format, samples, attachment)),
            scaled,
            depth: make("depth", DEPTH_FORMAT, samples, attachment),
        }
    }

    /// The visible rectangle as a scissor (x, y, width, height) on a
    /// `width`×`height` attachment of the scene (scaled from the target).
    pub fn scissor(&self, visible: Option<[u32; 4]>, width: u32, height: u32) -> Option<[u32; 4]> {
        let [x0, y0, x1, y1] = visible?;
        let (sx, sy) = (width as f32 / self.width as f32, height as f32 / self.height as f32);
        let x0 = ((x0 as f32 * sx).floor() as u32).min(width - 1);
        let y0 = ((y0 as f32 * sy).floor() as u32).min(height - 1);
        let x1 = ((x1 as f32 * sx).ceil() as u32).clamp(x0 + 1, width);
        let y1 = ((y1 as f32 * sy).ceil() as u32).clamp(y0 + 1, height);
        Some([x0, y0, x1 - x0, y1 - y0])
    }
}

/// 4× MSAA where the format can be multisampled and resolved, else 1×.
pub(crate) fn max_sample_count(adapter: &wgpu::Adapter, color_format: wgpu::TextureFormat) -> u32 {
    let flags = adapter.get_texture_format_features(color_format).flags;
    if flags.sample_count_supported(4) && flags.contains(wgpu::TextureFormatFeatureFlags::MULTISAMPLE_RESOLVE) {
        4
    } else {
        1
    }
}

/// The bilinear sampler the upscale pass reads the scaled scene with.
pub(crate) fn upscale_sampler(device: &wgpu::Device) -> wgpu::Sampler {
    device.create_sampler(&wgpu::SamplerDescriptor {
        label: Some("upscale"),
        mag_filter: wgpu::FilterMode::Linear,
        min_filter: wgpu::FilterMode::Linear,
        ..Default::default()
    })
}
