//! The render pipelines, one builder per pass: skinned meshes of each
//! [`MeshKind`], ground, terrain, sky and debug lines in the scene pass;
//! the shadow maps' depth-only pipelines; and the upscale of a reduced-size
//! scene. Each shader module is its WGSL parts concatenated behind the
//! settings' constants.

use std::borrow::Cow;

use crate::layouts::{Layouts, instance_layout, line_vertex_layout, vertex_layout};
use crate::mesh_kind::{Alpha, MeshKind, casts_masked};
use crate::settings::{GroundStyle, RenderSettings, ShadowFilter, SkyStyle};
use crate::targets::DEPTH_FORMAT;
use crate::terrain_mesh::terrain_vertex_layout;

/// A shader module from WGSL parts (the settings' constants first).
fn shader(device: &wgpu::Device, label: &str, parts: &[&str]) -> wgpu::ShaderModule {
    device.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some(label),
        source: wgpu::ShaderSource::Wgsl(Cow::Owned(parts.concat())),
    })
}

/// The compile-time switches the shaders read (plain constants, so a
/// disabled feature costs nothing in the compiled shader).
fn prelude(settings: &RenderSettings, alpha: Alpha) -> String {
    format!(
        "const SHADOWS: bool = {};\nconst PCF: bool = {};\nconst FINE_GRID: bool = {};\nconst ALPHA_MODE: u32 = {}u;\n",
        settings.shadows(),
        settings.shadow_filter == ShadowFilter::Pcf3x3,
        settings.ground == GroundStyle::FineGrid,
        alpha as u32,
    )
}

const COMMON_WGSL: &str = include_str!("../../../shaders/common.wgsl");
const LIGHTING_WGSL: &str = include_str!("../../../shaders/lighting.wgsl");
const SKINNING_WGSL: &str = include_str!("../../../shaders/skinning.wgsl");
const MATERIAL_WGSL: &str = include_str!("../../../shaders/material.wgsl");
const MESH_WGSL: &str = include_str!("../../../shaders/mesh.wgsl");
const SHADOW_WGSL: &str = include_str!("../../../shaders/shadow.wgsl");
const GROUND_WGSL: &str = include_str!("../../../shaders/ground.wgsl");
const SKY_WGSL: &str = include_str!("../../../shaders/sky.wgsl");
const FULL_SCREEN_WGSL: &str = include_str!("../../../shaders/fullscreen.wgsl");
const LINES_WGSL: &str = include_str!("../../../shaders/lines.wgsl");
const TERRAIN_WGSL: &str = include_str!("../../../shaders/terrain.wgsl");
const UPSCALE_WGSL: &str = include_str!("../../../shaders/upscale.wgsl");

/// Every pipeline, in the order a frame uses them. Mesh pipelines exist
/// for the kinds the uploaded models use (built in `add_model`).
pub(crate) struct Pipelines {
    pub shadow: wgpu::RenderPipeline,
    pub shadow_masked: Option<wgpu::RenderPipeline>,
    /// `None` with a flat sky (the pass clears to the horizon colour).
    pub sky: Option<wgpu::RenderPipeline>,
    /// The flat sky as a pass, for when the clear colour is another.
    pub flat_sky: Option<wgpu::RenderPipeline>,
    pub ground: wgpu::RenderPipeline,
    pub mesh: [Option<wgpu::RenderPipeline>; MeshKind::COUNT],
    pub lines: wgpu::RenderPipeline,
    pub overlay: wgpu::RenderPipeline,
    pub terrain: wgpu::RenderPipeline,
    pub upscale: wgpu::RenderPipeline,
    scene: ScenePass,
}

impl Pipelines {
    pub fn new(
        device: &wgpu::Device,
        layouts: &Layouts,
        color_format: wgpu::TextureFormat,
        settings: RenderSettings,
        kinds: &[bool; MeshKind::COUNT],
    ) -> Pipelines {
        let scene = ScenePass::new(color_format, settings);
        let (lines, overlay) = scene.lines(device, layouts);
        let mut pipelines = Pipelines {
            shadow: shadow_pipeline(device, layouts, false),
            shadow_masked: None,
            sky: (settings.sky == SkyStyle::Gradient).then(|| scene.sky(device, layouts, false)),
            flat_sky: (settings.sky == SkyStyle::Flat).then(|| scene.sky(device, layouts, true)),
            ground: scene.ground(device, layouts),
            mesh: Default::default(),
            lines,
            overlay,
            terrain: scene.terrain(device, layouts),
            upscale: upscale_pipeline(device, layouts, color_format),
            scene,
        };
        for (i, _) in kinds.iter().enumerate().filter(|(_, used)| **used) {
            pipelines.ensure(device, layouts, MeshKind::from_index(i));
        }
        pipelines
    }

    /// The mesh kinds whose pipelines exist (those the uploaded models use),
    /// to build again with new settings.
    pub fn kinds(&self) -> [bool; MeshKind::COUNT] {
        self.mesh.each_ref().map(Option::is_some)
    }

    /// Builds the pipelines `kind` needs if they do not exist yet.
    pub fn ensure(&mut self, device: &wgpu::Device, layouts: &Layouts, kind: MeshKind) {
        if self.mesh[kind.index()].is_none() {
            self.mesh[kind.index()] = Some(self.scene.mesh(device, layouts, kind));
        }
        if casts_masked(kind) && self.shadow_masked.is_none() {
            self.shadow_masked = Some(shadow_pipeline(device, layouts, true));
        }
    }
}

/// What every pipeline of the scene pass shares: its colour target,
/// multisampling, depth format and the settings' shader constants. Each
/// pipeline is one shader module with `vs_main` and `fs_main`.
struct ScenePass {
    settings: RenderSettings,
    /// Opaque surfaces replace the target (no blending: on a CPU
    /// rasteriser blending costs a read of every covered pixel).
    opaque: [Option<wgpu::ColorTargetState>; 1],
    blended: [Option<wgpu::ColorTargetState>; 1],
    multisample: wgpu::MultisampleState,
}

impl ScenePass {
    fn new(color_format: wgpu::TextureFormat, settings: RenderSettings) -> ScenePass {
        let target =
            |blend| [Some(wgpu::ColorTargetState { format: color_format, blend, write_mask: wgpu::ColorWrites::ALL })];
        ScenePass {
            settings,
            opaque: target(None),
            blended: target(Some(wgpu::BlendState::ALPHA_BLENDING)),
            multisample: wgpu::MultisampleState {
                count: settings.msaa_samples,
                mask: !0,
                alpha_to_coverage_enabled: false,
            },
        }
    }

    fn depth(write: bool, compare: wgpu::CompareFunction) -> Option<wgpu::DepthStencilState> {
        Some(wgpu::DepthStencilState {
            format: DEPTH_FORMAT,
            depth_write_enabled: Some(write),
            depth_compare: Some(compare),
            stencil: wgpu::StencilState::default(),
            bias: wgpu::DepthBiasState::default(),
        })
    }

    #[allow(clippy::too_many_arguments)]
    fn pipeline(
        &self,
        device: &wgpu::Device,
        label: &str,
        layout: &wgpu::PipelineLayout,
        module: &wgpu::ShaderModule,
        buffers: &[Option<wgpu::VertexBufferLayout>],
        primitive: wgpu::PrimitiveState,
        depth_stencil: Option<wgpu::DepthStencilState>,
        blended: bool,
    ) -> wgpu::RenderPipeline {
        device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some(label),
            layout: Some(layout),
            vertex: wgpu::VertexState {
                module,
                entry_point: Some("vs_main"),
                compilation_options: Default::default(),
                buffers,
            },
            primitive,
            depth_stencil,
            multisample: self.multisample,
            fragment: Some(wgpu::FragmentState {
                module,
                entry_point: Some("fs_main"),
                compilation_options: Default::default(),
                targets: if blended { &self.blended } else { &self.opaque },
            }),
            multiview_mask: None,
            cache: None,
        })
    }

    fn triangles() -> wgpu::PrimitiveState {
        wgpu::PrimitiveState { topology: wgpu::PrimitiveTopology::TriangleList, ..Default::default() }
    }

    /// Skinned, lit, shadowed meshes (`mesh.wgsl`) of one kind: groups lit
    /// globals, palette, material. Single-sided materials cull back faces
    /// (glTF's counter-clockwise front); blended ones do not write depth.
    fn mesh(&self, device: &wgpu::Device, layouts: &Layouts, kind: MeshKind) -> wgpu::RenderPipeline {
        let layout =
            Layouts::pipeline_layout(device, "mesh", &[&layouts.lit_globals, &layouts.palette, &layouts.material]);
        let module = shader(
            device,
            "mesh.wgsl",
            &[
                &prelude(&self.settings, kind.alpha),
                COMMON_WGSL,
                LIGHTING_WGSL,
                &layouts.palette_storage.wgsl(),
                SKINNING_WGSL,
                MATERIAL_WGSL,
                MESH_WGSL,
            ],
        );
        let blended = kind.alpha == Alpha::Blend;
        let depth = Self::depth(!blended, wgpu::CompareFunction::Less);
        let primitive = wgpu::PrimitiveState {
            cull_mode: (!kind.double_sided).then_some(wgpu::Face::Back),
            front_face: wgpu::FrontFace::Ccw,
            ..Self::triangles()
        };
        let label = format!("mesh {kind:?}");
        let buffers = [Some(vertex_layout()), Some(instance_layout())];
        self.pipeline(device, &label, &layout, &module, &buffers, primitive, depth, blended)
    }

    /// The grid on y = 0, receiving the shadow (`ground.wgsl`).
    fn ground(&self, device: &wgpu::Device, layouts: &Layouts) -> wgpu::RenderPipeline {
        let layout = Layouts::pipeline_layout(device, "ground", &[&layouts.lit_globals]);
        let prelude = prelude(&self.settings, Alpha::Opaque);
        let module = shader(device, "ground.wgsl", &[&prelude, COMMON_WGSL, LIGHTING_WGSL, GROUND_WGSL]);
        let depth = Self::depth(true, wgpu::CompareFunction::Less);
        self.pipeline(device, "ground", &layout, &module, &[], Self::triangles(), depth, false)
    }

    /// A height field's mesh, receiving the shadow (`terrain.wgsl`).
    fn terrain(&self, device: &wgpu::Device, layouts: &Layouts) -> wgpu::RenderPipeline {
        let layout = Layouts::pipeline_layout(device, "terrain", &[&layouts.lit_globals]);
        let prelude = prelude(&self.settings, Alpha::Opaque);
        let module = shader(device, "terrain.wgsl", &[&prelude, COMMON_WGSL, LIGHTING_WGSL, TERRAIN_WGSL]);
        let depth = Self::depth(true, wgpu::CompareFunction::Less);
        let buffers = [Some(terrain_vertex_layout())];
        self.pipeline(device, "terrain", &layout, &module, &buffers, Self::triangles(), depth, false)
    }

    /// The sky gradient (`sky.wgsl`; `flat`: the horizon colour) on the far
    /// plane, drawn after the opaque scene where nothing else was (depth
    /// test, no write).
    fn sky(&self, device: &wgpu::Device, layouts: &Layouts, flat: bool) -> wgpu::RenderPipeline {
        let layout = Layouts::pipeline_layout(device, "sky", &[&layouts.globals]);
        let flat = format!("const FLAT_SKY: bool = {flat};\n");
        let module = shader(device, "sky.wgsl", &[&flat, COMMON_WGSL, FULL_SCREEN_WGSL, SKY_WGSL]);
        let depth = Self::depth(false, wgpu::CompareFunction::LessEqual);
        self.pipeline(device, "sky", &layout, &module, &[], Self::triangles(), depth, false)
    }

    /// Debug lines (`lines.wgsl`): depth-tested, and an overlay drawn on top.
    fn lines(&self, device: &wgpu::Device, layouts: &Layouts) -> (wgpu::RenderPipeline, wgpu::RenderPipeline) {
        let layout = Layouts::pipeline_layout(device, "lines", &[&layouts.globals]);
        let module = shader(device, "lines.wgsl", &[COMMON_WGSL, LINES_WGSL]);
        let buffers = [Some(line_vertex_layout())];
        let lines = wgpu::PrimitiveState { topology: wgpu::PrimitiveTopology::LineList, ..Default::default() };
        let tested = Self::depth(false, wgpu::CompareFunction::LessEqual);
        let overlay = Self::depth(false, wgpu::CompareFunction::Always);
        (
            self.pipeline(device, "lines", &layout, &module, &buffers, lines, tested, true),
            self.pipeline(device, "overlay lines", &layout, &module, &buffers, lines, overlay, true),
        )
    }
}

/// The shadow map's depth-only pipeline (`shadow.wgsl`, the mesh shader's
/// skinning): groups globals, palette; back faces culled (half the
/// triangles to rasterise), for opaque single-sided materials. `masked`
/// adds the material (group 2) and a fragment stage that discards texels
/// below the alpha cutoff, culls nothing, and draws every other material
/// (an opaque material's cutoff is 0).
fn shadow_pipeline(device: &wgpu::Device, layouts: &Layouts, masked: bool) -> wgpu::RenderPipeline {
    let (label, groups): (&str, &[&wgpu::BindGroupLayout]) = if masked {
        ("shadow (alpha cutout)", &[&layouts.globals, &layouts.palette, &layouts.material])
    } else {
        ("shadow", &[&layouts.globals, &layouts.palette])
    };
    let layout = Layouts::pipeline_layout(device, label, groups);
    let module = shader(
        device,
        "shadow.wgsl",
        &[COMMON_WGSL, &layouts.palette_storage.wgsl(), SKINNING_WGSL, MATERIAL_WGSL, SHADOW_WGSL],
    );
    device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
        label: Some(label),
        layout: Some(&layout),
        vertex: wgpu::VertexState {
            module: &module,
            entry_point: Some(if masked { "vs_masked" } else { "vs_main" }),
            compilation_options: Default::default(),
            buffers: &[Some(vertex_layout()), Some(instance_layout())],
        },
        primitive: wgpu::PrimitiveState { cull_mode: (!masked).then_some(wgpu::Face::Back), ..ScenePass::triangles() },
        depth_stencil: Some(wgpu::DepthStencilState {
            format: DEPTH_FORMAT,
            depth_write_enabled: Some(true),
            depth_compare: Some(wgpu::CompareFunction::Less),
            stencil: wgpu::StencilState::default(),
            // Slope-scaled bias against shadow acne on the lit side.
            bias: wgpu::DepthBiasState { constant: 2, slope_scale: 2.0, clamp: 0.0 },
        }),
        multisample: wgpu::MultisampleState::default(),
        fragment: masked.then(|| wgpu::FragmentState {
            module: &module,
            entry_point: Some("fs_masked"),
            compilation_options: Default::default(),
            targets: &[],
        }),
        multiview_mask: None,
        cache: None,
    })
}

/// The scaled scene onto the whole target, bilinear (`upscale.wgsl`).
fn upscale_pipeline(
    device: &wgpu::Device,
    layouts: &Layouts,
    color_format: wgpu::TextureFormat,
) -> wgpu::RenderPipeline {
    let layout = Layouts::pipeline_layout(device, "upscale", &[&layouts.upscale]);
    let decode = format!("const DECODE_SRGB: bool = {};\n", color_format.is_srgb());
    let module = shader(device, "upscale.wgsl", &[&decode, FULL_SCREEN_WGSL, UPSCALE_WGSL]);
    device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
        label: Some("upscale"),
        layout: Some(&layout),
        vertex: wgpu::VertexState {
            module: &module,
            entry_point: Some("vs_main"),
            compilation_options: Default::default(),
            buffers: &[],
        },
        primitive: ScenePass::triangles(),
        depth_stencil: None,
        multisample: wgpu::MultisampleState::default(),
        fragment: Some(wgpu::FragmentState {
            module: &module,
            entry_point: Some("fs_main"),
            compilation_options: Default::default(),
            targets: &[Some(wgpu::ColorTargetState {
                format: color_format,
                blend: None,
                write_mask: wgpu::ColorWrites::ALL,
            })],
        }),
        multiview_mask: None,
        cache: None,
    })
}
