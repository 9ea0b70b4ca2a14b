//! Quality settings of the renderer and the presets chosen from the adapter.
//!
//! On a software rasteriser (Mesa lavapipe/llvmpipe, WARP, SwiftShader)
//! every shaded pixel costs CPU time, so the cheap preset renders the 3D
//! scene with fewer samples and texels; on a GPU the full preset is as
//! cheap as it looks, and it is the renderer's default.
//! [`Renderer::set_settings`](crate::Renderer::set_settings) applies a
//! change (rebuilding targets and pipelines, never per frame).

use std::fmt;
use std::str::FromStr;

/// How the shadow map is filtered.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ShadowFilter {
    /// 3×3 bilinear comparison taps: soft edges.
    Pcf3x3,
    /// One bilinear comparison tap (a 2×2 filter): harder edges, 9× fewer lookups.
    Single,
}

/// How the sky behind the scene is drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SkyStyle {
    /// Horizon-to-zenith gradient per pixel.
    Gradient,
    /// The horizon colour (a clear, no shader).
    Flat,
}

/// How the ground plane is drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GroundStyle {
    /// 1 m and 0.25 m grid lines, antialiased, fading with distance.
    FineGrid,
    /// The 1 m lines only.
    CoarseGrid,
}

/// What the renderer spends per frame. Compare with `==` to see whether a
/// change needs [`Renderer::set_settings`](crate::Renderer::set_settings).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RenderSettings {
    /// Multisampling of the scene: 1 or 4 (4 falls back to 1 where the
    /// target format cannot be multisampled).
    pub msaa_samples: u32,
    /// Side of the square shadow map in texels
    /// ([`MIN_SHADOW_MAP`]..=[`MAX_SHADOW_MAP`]); 0 draws no shadow.
    pub shadow_map_size: u32,
    pub shadow_filter: ShadowFilter,
    pub sky: SkyStyle,
    pub ground: GroundStyle,
    /// The scene is drawn at this fraction of the target's size
    /// ([`MIN_RENDER_SCALE`]..=1) and scaled up (bilinear) into it;
    /// whatever is drawn into the target afterwards (the app's panels)
    /// keeps the full resolution.
    pub render_scale: f32,
}

pub const MIN_SHADOW_MAP: u32 = 256;
pub const MAX_SHADOW_MAP: u32 = 4096;
pub const MIN_RENDER_SCALE: f32 = 0.25;

/// The named presets (`--quality` in the app).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Quality {
    /// [`RenderSettings::for_adapter`]: low on a software rasteriser, else high.
    #[default]
    Auto,
    Low,
    High,
}

impl FromStr for Quality {
    type Err = String;
    fn from_str(s: &str) -> Result<Quality, String> {
        match s {
            "auto" => Ok(Quality::Auto),
            "low" => Ok(Quality::Low),
            "high" => Ok(Quality::High),
            _ => Err(format!("unknown quality '{s}' (auto, low, high)")),
        }
    }
}

impl fmt::Display for Quality {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Quality::Auto => "auto",
            Quality::Low => "low",
            Quality::High => "high",
        })
    }
}

impl Default for RenderSettings {
    fn default() -> Self {
        RenderSettings::HIGH
    }
}

impl RenderSettings {
    /// Everything on: what a GPU draws without noticing.
    pub const HIGH: RenderSettings = RenderSettings {
        msaa_samples: 4,
        shadow_map_size: 2048,
        shadow_filter: ShadowFilter::Pcf3x3,
        sky: SkyStyle::Gradient,
        ground: GroundStyle::FineGrid,
        render_scale: 1.0,
    };

    /// For software rasterisers, from measurements on Mesa lavapipe (see
    /// docs/performance.md): no MSAA (it halves the frame time), a 512²
    /// single-tap shadow (rasterising and sampling the 2048² map with 3×3
    /// PCF cost a third of a frame), a flat sky. The fine grid and the full
    /// resolution stay: the grid costs nothing measurable, and scaling the
    /// scene up again costs about what drawing fewer pixels saves.
    pub const LOW: RenderSettings = RenderSettings {
        msaa_samples: 1,
        shadow_map_size: 512,
        shadow_filter: ShadowFilter::Single,
        sky: SkyStyle::Flat,
        ground: GroundStyle::FineGrid,
        render_scale: 1.0,
    };

    pub fn preset(quality: Quality, adapter: &wgpu::AdapterInfo) -> RenderSettings {
        match quality {
            Quality::Auto => RenderSettings::for_adapter(adapter),
            Quality::Low => RenderSettings::LOW,
            Quality::High => RenderSettings::HIGH,
        }
    }

    /// [`LOW`](Self::LOW) on a software rasteriser ([`is_software_adapter`]), else [`HIGH`](Self::HIGH).
    pub fn for_adapter(adapter: &wgpu::AdapterInfo) -> RenderSettings {
        if is_software_adapter(adapter) { RenderSettings::LOW } else { RenderSettings::HIGH }
    }

    /// The same settings brought into the supported ranges: MSAA 1 or 4, a
    /// shadow map of 0 or a power of two in range, a finite render scale in range.
    pub fn sanitized(self) -> RenderSettings {
        let shadow_map_size = match self.shadow_map_size {
            0 => 0,
            s => s.clamp(MIN_SHADOW_MAP, MAX_SHADOW_MAP).next_power_of_two().min(MAX_SHADOW_MAP),
        };
        let render_scale =
            if self.render_scale.is_finite() { self.render_scale.clamp(MIN_RENDER_SCALE, 1.0) } else { 1.0 };
        RenderSettings {
            msaa_samples: if self.msaa_samples >= 4 { 4 } else { 1 },
            shadow_map_size,
            render_scale,
            ..self
        }
    }

    pub fn shadows(&self) -> bool {
        self.shadow_map_size > 0
    }

    /// The scene's size for a target of `width`×`height`.
    pub fn scene_size(&self, width: u32, height: u32) -> (u32, u32) {
        let s = self.render_scale;
        if s >= 1.0 {
            return (width, height);
        }
        let scaled = |v: u32| ((v as f32 * s).round() as u32).clamp(1, v.max(1));
        (scaled(width), scaled(height))
    }
}

/// Whether the adapter rasterises on the CPU: wgpu's device type `Cpu`, or
/// a name of a known software rasteriser (some drivers report them as
/// `Other` or `VirtualGpu`).
pub fn is_software_adapter(adapter: &wgpu::AdapterInfo) -> bool {
    if adapter.device_type == wgpu::DeviceType::Cpu {
        return true;
    }
    let name = adapter.name.to_ascii_lowercase();
    let driver = adapter.driver.to_ascii_lowercase();
    ["llvmpipe", "lavapipe", "softpipe", "swiftshader", "warp", "microsoft basic render"]
        .iter()
        .any(|s| name.contains(s) || driver.contains(s))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn adapter(name: &str, device_type: wgpu::DeviceType) -> wgpu::AdapterInfo {
        wgpu::AdapterInfo { name: name.into(), ..wgpu::AdapterInfo::new(device_type, wgpu::Backend::Vulkan) }
    }

    #[test]
    fn software_adapters_get_the_cheap_preset() {
        let lavapipe = adapter("llvmpipe (LLVM 15.0.6, 256 bits)", wgpu::DeviceType::Cpu);
        assert_eq!(RenderSettings::for_adapter(&lavapipe), RenderSettings::LOW);
        let warp = adapter("Microsoft Basic Render Driver", wgpu::DeviceType::Other);
        assert!(is_software_adapter(&warp));
        let swiftshader = adapter("SwiftShader Device (Subzero)", wgpu::DeviceType::Other);
        assert!(is_software_adapter(&swiftshader));
        let gpu = adapter("NVIDIA GeForce RTX 3060", wgpu::DeviceType::DiscreteGpu);
        assert_eq!(RenderSettings::for_adapter(&gpu), RenderSettings::HIGH);
        assert_eq!(RenderSettings::preset(Quality::Low, &gpu), RenderSettings::LOW);
        assert_eq!(RenderSettings::preset(Quality::High, &lavapipe), RenderSettings::HIGH);
    }

    #[test]
    fn sanitized_settings_are_in_range() {
        let wild =
            RenderSettings { msaa_samples: 3, shadow_map_size: 3000, render_scale: f32::NAN, ..RenderSettings::HIGH };
        let s = wild.sanitized();
        assert_eq!((s.msaa_samples, s.shadow_map_size, s.render_scale), (1, 4096, 1.0));
        let s = RenderSettings { shadow_map_size: 1, render_scale: 0.01, ..RenderSettings::LOW }.sanitized();
        assert_eq!((s.shadow_map_size, s.render_scale), (MIN_SHADOW_MAP, MIN_RENDER_SCALE));
        assert_eq!(RenderSettings::HIGH.sanitized(), RenderSettings::HIGH);
        assert_eq!(RenderSettings::LOW.sanitized(), RenderSettings::LOW);
        let three_quarters = RenderSettings { render_scale: 0.75, ..RenderSettings::LOW };
        assert_eq!(three_quarters.scene_size(1280, 720), (960, 540));
        assert_eq!(RenderSettings::HIGH.scene_size(1280, 720), (1280, 720));
        assert_eq!("low".parse::<Quality>(), Ok(Quality::Low));
        assert!("ultra".parse::<Quality>().is_err());
    }
}
