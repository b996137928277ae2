//! The wgpu side: one device per process, a pipeline per program, offscreen targets, readback.
//!
//! In: a [`Bound`] program and its scene. Out: a [`Frame`]: the `Rgba32Float` colour target as
//! read back (exact statistics, NaN/Inf counts), the depth target (coverage), and the 8-bit image
//! GL's default framebuffer would hold (linear values clamped and rounded, no sRGB encode).
//! wgpu errors are captured with error scopes and returned, never panicked on.

use std::borrow::Cow;
use std::sync::{Arc, Mutex, OnceLock};
use std::time::{Duration, Instant};

use super::bind::Bound;
use super::bind::ResourceKind;
use crate::roles::profile::Attribute;
use crate::scene::Scene;
use crate::source::Stage;

#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    #[error("no GPU adapter (on a machine without a GPU install lavapipe: `apt-get install -y mesa-vulkan-drivers`): {0}")]
    NoAdapter(String),
    #[error("cannot open the GPU device: {0}")]
    Device(String),
    #[error("the program has no {0} entry point")]
    MissingStage(&'static str),
    #[error("wgpu refused the program: {0}")]
    Pipeline(String),
    #[error("rendering failed: {0}")]
    Draw(String),
}

/// The adapter and driver, recorded with reference images.
#[derive(Debug, Clone, serde::Serialize)]
pub struct AdapterInfo {
    pub name: String,
    pub driver: String,
    pub driver_info: String,
    pub backend: String,
    pub device_type: String,
}

/// One device, reused by every render in the process.
pub struct Renderer {
    device: wgpu::Device,
    queue: wgpu::Queue,
    pub info: AdapterInfo,
    errors: Arc<Mutex<Vec<String>>>,
    /// wgpu's error scopes go wrong when threads interleave them on one device; lavapipe uses
    /// every core for one draw anyway, so renders take turns.
    gate: Mutex<()>,
    /// The textures uploaded last (see [`Renderer::upload`]), most recent last.
    textures: Mutex<Vec<Uploaded>>,
}

/// An image on the device, with its mip chain when `mipmaps`.
struct Uploaded {
    image: Arc<crate::scene::texture::TextureImage>,
    mipmaps: bool,
    view: wgpu::TextureView,
}

/// Uploaded textures kept for reuse: a batch of scenes (grade's, a sweep's) that reads the same
/// images, from one `Arc` or loaded again per scene, uploads and mipmaps each once.
const KEPT_TEXTURES: usize = 8;

/// What a render produced.
#[derive(Debug, Clone)]
pub struct Frame {
    pub width: u32,
    pub height: u32,
    /// Linear RGBA as the shader wrote it (unclamped), row 0 at the top.
    pub rgba: Vec<[f32; 4]>,
    /// Window-space depth in [0, 1]; 1.0 where nothing was drawn.
    pub depth: Vec<f32>,
    /// Time spent in the draw and the readback (not pipeline creation).
    pub draw_time: Duration,
}

impl crate::reference::LinearImage for Frame {
    fn linear_rgba(&self) -> &[[f32; 4]] {
        &self.rgba
    }
    fn coverage(&self) -> Vec<bool> {
        self.coverage_mask()
    }
}

impl Frame {
    /// Pixels the object covers (depth test passed somewhere).
    pub fn coverage_mask(&self) -> Vec<bool> {
        self.depth.iter().map(|d| *d < 1.0).collect()
    }
    pub fn covered(&self) -> usize {
        self.depth.iter().filter(|d| **d < 1.0).count()
    }
    /// Pixels with a NaN or an infinite channel.
    pub fn nan_inf(&self) -> (usize, usize) {
        let nan = self
            .rgba
            .iter()
            .filter(|p| p.iter().any(|c| c.is_nan()))
            .count();
        let inf = self
            .rgba
            .iter()
            .filter(|p| p.iter().any(|c| c.is_infinite()))
            .count();
        (nan, inf)
    }
    /// The 8-bit image GL's default framebuffer would hold: clamp to [0, 1], round, no sRGB.
    /// NaN (undefined in GL) is written as 0.
    pub fn to_rgba8(&self) -> image::RgbaImage {
        let data = self
            .rgba
            .iter()
            .flat_map(|p| p.map(|c| unorm8(c) as u8))
            .collect();
        image::RgbaImage::from_raw(self.width, self.height, data).expect("size matches")
    }
}

/// One channel as GL's default framebuffer stores it: clamped to [0, 1], `* 255`, rounded half
/// away from zero (`f32::round`), NaN as 0; in 0..=255.
#[inline]
pub(crate) fn unorm8(c: f32) -> u32 {
    // f32::max returns the other operand for NaN: NaN becomes 0 (clamp would keep the NaN).
    #[allow(clippy::manual_clamp)]
    let x = c.max(0.0).min(1.0) * 255.0;
    // Adding 1.5 * 2^23 rounds x to an integer (ties to even), held in the low mantissa bits;
    // `x - r` is exact, and moving the ties it rounded down up gives f32::round. Plain float
    // and integer operations, so loops over it vectorize (f32::round and the saturating `as`
    // casts do not, on baseline x86-64).
    const M: f32 = 12_582_912.0;
    let y = x + M;
    let r = y - M;
    (y.to_bits() & 0x1ff) + u32::from(x - r >= 0.5)
}

static SHARED: OnceLock<Result<Renderer, String>> = OnceLock::new();

impl Renderer {
    /// Opens the first adapter wgpu finds (a real GPU, or lavapipe on a CPU-only machine).
    pub fn new() -> Result<Renderer, RenderError> {
        let mut desc = wgpu::InstanceDescriptor::new_without_display_handle_from_env();
        if std::env::var_os("WGPU_BACKEND").is_none() {
            desc.backends = wgpu::Backends::VULKAN | wgpu::Backends::GL;
        }
        let instance = wgpu::Instance::new(desc);
        let adapter = pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions {
            power_preference: wgpu::PowerPreference::HighPerformance,
            force_fallback_adapter: false,
            compatible_surface: None,
            ..Default::default()
        }))
        .map_err(|e| RenderError::NoAdapter(e.to_string()))?;
        let ai = adapter.get_info();
        let info = AdapterInfo {
            name: ai.name.clone(),
            driver: ai.driver.clone(),
            driver_info: ai.driver_info.clone(),
            backend: format!("{:?}", ai.backend),
            device_type: format!("{:?}", ai.device_type),
        };
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("shadecheck"),
            required_features: wgpu::Features::empty(),
            required_limits: adapter.limits(),
            ..Default::default()
        }))
        .map_err(|e| RenderError::Device(e.to_string()))?;
        let errors = Arc::new(Mutex::new(Vec::new()));
        let sink = errors.clone();
        device.on_uncaptured_error(Arc::new(move |e| {
            if let Ok(mut v) = sink.lock() {
                v.push(e.to_string());
            }
        }));
        Ok(Renderer {
            device,
            queue,
            info,
            errors,
            gate: Mutex::new(()),
            textures: Mutex::new(Vec::new()),
        })
    }

    /// The process-wide renderer if something has opened it; never opens one.
    pub fn opened() -> Option<&'static Renderer> {
        SHARED.get().and_then(|r| r.as_ref().ok())
    }

    /// The process-wide renderer, opened on first use.
    pub fn shared() -> Result<&'static Renderer, RenderError> {
        SHARED
            .get_or_init(|| Renderer::new().map_err(|e| e.to_string()))
            .as_ref()
            .map_err(|e| RenderError::NoAdapter(e.clone()))
    }

    fn take_errors(&self) -> Option<String> {
        let mut v = self.errors.lock().ok()?;
        if v.is_empty() {
            None
        } else {
            Some(std::mem::take(&mut *v).join("; "))
        }
    }

    /// Builds the pipeline for `bound` and draws the scene's mesh once.
    pub fn render(&self, bound: &Bound, scene: &Scene) -> Result<Frame, RenderError> {
        let prepared = self.prepare(bound, scene)?;
        self.draw(&prepared, scene)
    }

    /// Everything that does not change between frames: pipeline, buffers, targets.
    pub fn prepare(&self, bound: &Bound, scene: &Scene) -> Result<Prepared, RenderError> {
        let program = bound.program;
        let vs = program
            .entry(Stage::Vertex)
            .ok_or(RenderError::MissingStage("vertex"))?;
        let fs = program
            .entry(Stage::Fragment)
            .ok_or(RenderError::MissingStage("fragment"))?;
        let device = &self.device;
        let _turn = self.gate.lock().unwrap_or_else(|e| e.into_inner());
        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);

        let module_of = |unit: usize| {
            device.create_shader_module(wgpu::ShaderModuleDescriptor {
                label: None,
                source: wgpu::ShaderSource::Naga(Cow::Owned(program.units[unit].module.clone())),
            })
        };
        let vs_module = module_of(vs.unit);
        let fs_module = if fs.unit == vs.unit {
            vs_module.clone()
        } else {
            module_of(fs.unit)
        };

        let views = self.resource_views(bound);
        let (layouts, groups, uniforms) = self.bind_groups(bound, &views);
        let layout_refs: Vec<Option<&wgpu::BindGroupLayout>> = layouts.iter().map(Some).collect();
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: None,
            bind_group_layouts: &layout_refs,
            immediate_size: 0,
        });

        let mesh = &scene.mesh;
        let (attributes, neutral_attributes) = vertex_attributes(bound);
        let neutral_buffer = (!neutral_attributes.is_empty()).then(|| {
            let mut data = [0u8; 32];
            for c in data[16..].chunks_exact_mut(4) {
                c.copy_from_slice(&1.0f32.to_le_bytes());
            }
            create_init(&self.device, &self.queue, &data, wgpu::BufferUsages::VERTEX)
        });
        let (vertex_buffer, index_buffer) = self.mesh_buffers(mesh);

        let vs_ep = program.entry_point(vs).name.clone();
        let fs_ep = program.entry_point(fs).name.clone();
        let color_targets: Vec<Option<wgpu::ColorTargetState>> =
            crate::check::outputs(&program.units[fs.unit].module, program.entry_point(fs))
                .iter()
                .map(|_| {
                    Some(wgpu::ColorTargetState {
                        format: wgpu::TextureFormat::Rgba32Float,
                        blend: None,
                        write_mask: wgpu::ColorWrites::ALL,
                    })
                })
                .collect();
        if color_targets.is_empty() {
            return Err(RenderError::Pipeline(
                "the fragment stage writes no colour output".into(),
            ));
        }
        let mut buffers = vec![Some(wgpu::VertexBufferLayout {
            array_stride: 32,
            step_mode: wgpu::VertexStepMode::Vertex,
            attributes: &attributes,
        })];
        if neutral_buffer.is_some() {
            buffers.push(Some(wgpu::VertexBufferLayout {
                array_stride: 0,
                step_mode: wgpu::VertexStepMode::Vertex,
                attributes: &neutral_attributes,
            }));
        }
        let pipeline = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("program"),
            layout: Some(&pipeline_layout),
            vertex: wgpu::VertexState {
                module: &vs_module,
                entry_point: Some(&vs_ep),
                compilation_options: Default::default(),
                buffers: &buffers,
            },
            primitive: wgpu::PrimitiveState {
                topology: wgpu::PrimitiveTopology::TriangleList,
                front_face: wgpu::FrontFace::Ccw,
                cull_mode: None, // GL's default: no culling
                ..Default::default()
            },
            depth_stencil: Some(wgpu::DepthStencilState {
                format: wgpu::TextureFormat::Depth32Float,
                depth_write_enabled: Some(true),
                depth_compare: Some(if scene.render.depth_test {
                    wgpu::CompareFunction::Less
                } else {
                    wgpu::CompareFunction::Always
                }),
                stencil: Default::default(),
                bias: Default::default(),
            }),
            multisample: Default::default(),
            fragment: Some(wgpu::FragmentState {
                module: &fs_module,
                entry_point: Some(&fs_ep),
                compilation_options: Default::default(),
                targets: &color_targets,
            }),
            multiview_mask: None,
            cache: None,
        });
        let (w, h) = (scene.render.width, scene.render.height);
        let targets = Targets::new(device, w, h, color_targets.len());
        if let Some(e) = pollster::block_on(scope.pop()) {
            return Err(RenderError::Pipeline(e.to_string()));
        }
        if let Some(e) = self.take_errors() {
            return Err(RenderError::Pipeline(e));
        }
        Ok(Prepared {
            pipeline,
            groups,
            uniforms,
            mesh_source: scene.object.mesh.clone(),
            resources: bound.resources.clone(),
            depth_test: scene.render.depth_test,
            vertex_buffer,
            neutral_buffer,
            index_buffer,
            index_count: mesh.indices.len() as u32,
            colors: targets.colors,
            depth: targets.depth,
            readback: targets.readback,
            color_row: targets.color_row,
            depth_row: targets.depth_row,
            width: w,
            height: h,
        })
    }

    /// The texture view or sampler of each of `bound`'s resources, by (group, binding).
    fn resource_views(&self, bound: &Bound) -> Vec<ResourceView> {
        bound
            .resources
            .iter()
            .map(|r| match &r.kind {
                ResourceKind::Sampler(s) => {
                    (r.group, r.binding, None, Some(sampler(&self.device, s)))
                }
                ResourceKind::Texture2d { image, mipmaps } => {
                    (r.group, r.binding, Some(self.upload(image, *mipmaps)), None)
                }
                ResourceKind::TextureCube(texel) => {
                    (r.group, r.binding, Some(self.stand_in(true, *texel)), None)
                }
                ResourceKind::CubeMap(faces) => {
                    (r.group, r.binding, Some(self.upload_cube(faces)), None)
                }
            })
            .collect()
    }

    /// Bind groups: one per group index up to the highest used, uniform buffers (written with
    /// `bound`'s bytes) and textures and samplers visible to both stages. Gives the layouts,
    /// the groups and the uniform buffers as (group, binding, buffer).
    fn bind_groups(&self, bound: &Bound, views: &[ResourceView]) -> BindGroups {
        let device = &self.device;
        let max_group = bound
            .buffers
            .iter()
            .map(|b| b.group)
            .chain(bound.resources.iter().map(|r| r.group))
            .max();
        let mut layouts = Vec::new();
        let mut groups = Vec::new();
        let mut uniforms = Vec::new();
        let Some(max_group) = max_group else {
            return (layouts, groups, uniforms);
        };
        for g in 0..=max_group {
            let entries = layout_entries(bound, g);
            let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
                label: None,
                entries: &entries,
            });
            let buffers: Vec<(u32, wgpu::Buffer)> = bound
                .buffers
                .iter()
                .filter(|b| b.group == g)
                .map(|b| {
                    let buf = device.create_buffer(&wgpu::BufferDescriptor {
                        label: None,
                        size: b.data.len().max(16) as u64,
                        usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
                        mapped_at_creation: false,
                    });
                    self.queue.write_buffer(&buf, 0, &b.data);
                    (b.binding, buf)
                })
                .collect();
            let mut group_entries: Vec<_> = buffers
                .iter()
                .map(|(binding, buf)| wgpu::BindGroupEntry {
                    binding: *binding,
                    resource: buf.as_entire_binding(),
                })
                .collect();
            for (rg, binding, view, sampler) in views {
                if *rg != g {
                    continue;
                }
                let resource = match (view, sampler) {
                    (Some(v), _) => wgpu::BindingResource::TextureView(v),
                    (_, Some(s)) => wgpu::BindingResource::Sampler(s),
                    _ => continue,
                };
                group_entries.push(wgpu::BindGroupEntry {
                    binding: *binding,
                    resource,
                });
            }
            uniforms.extend(buffers.iter().map(|(b, buf)| (g, *b, buf.clone())));
            groups.push(device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: None,
                layout: &layout,
                entries: &group_entries,
            }));
            layouts.push(layout);
        }
        (layouts, groups, uniforms)
    }

    /// A 2D texture of an image, with its mip chain when `mipmaps`: the one uploaded before when
    /// one of the last [`KEPT_TEXTURES`] had the same texels (the same `Arc` or an equal image),
    /// else level 0 written from the image itself and each level below from the one above.
    fn upload(
        &self,
        image: &Arc<crate::scene::texture::TextureImage>,
        mipmaps: bool,
    ) -> wgpu::TextureView {
        let mut kept = self.textures.lock().unwrap_or_else(|e| e.into_inner());
        let same = |u: &Uploaded| {
            u.mipmaps == mipmaps && (Arc::ptr_eq(&u.image, image) || *u.image == **image)
        };
        if let Some(i) = kept.iter().position(same) {
            let u = kept.remove(i);
            let view = u.view.clone();
            kept.push(u);
            return view;
        }
        let below = if mipmaps {
            image.mip_levels()
        } else {
            Vec::new()
        };
        let texture = self.device.create_texture(&wgpu::TextureDescriptor {
            label: Some("scene texture"),
            size: wgpu::Extent3d {
                width: image.width,
                height: image.height,
                depth_or_array_layers: 1,
            },
            mip_level_count: 1 + below.len() as u32,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: wgpu::TextureFormat::Rgba8Unorm,
            usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
            view_formats: &[],
        });
        for (level, l) in std::iter::once(&**image).chain(&below).enumerate() {
            self.queue.write_texture(
                wgpu::TexelCopyTextureInfo {
                    texture: &texture,
                    mip_level: level as u32,
                    origin: wgpu::Origin3d::ZERO,
                    aspect: wgpu::TextureAspect::All,
                },
                &l.rgba,
                wgpu::TexelCopyBufferLayout {
                    offset: 0,
                    bytes_per_row: Some(4 * l.width),
                    rows_per_image: Some(l.height),
                },
                wgpu::Extent3d {
                    width: l.width,
                    height: l.height,
                    depth_or_array_layers: 1,
                },
            );
        }
        let view = texture.create_view(&wgpu::TextureViewDescriptor::default());
        if kept.len() >= KEPT_TEXTURES {
            kept.remove(0);
        }
        kept.push(Uploaded {
            image: image.clone(),
            mipmaps,
            view: view.clone(),
        });
        view
    }

    /// Uploads an image (with its mip chain when `mipmaps`) now and waits until the device has
    /// it, as the first render reading it would: what a texture costs, measured alone
    /// (`examples/texture_cost.rs`).
    pub fn upload_texture(
        &self,
        image: &Arc<crate::scene::texture::TextureImage>,
        mipmaps: bool,
    ) -> Result<(), RenderError> {
        let _turn = self.gate.lock().unwrap_or_else(|e| e.into_inner());
        let view = self.upload(image, mipmaps);
        self.queue.submit([]);
        self.device
            .poll(wgpu::PollType::Wait {
                submission_index: None,
                timeout: None,
            })
            .map_err(|e| RenderError::Draw(e.to_string()))?;
        drop(view);
        Ok(())
    }

    /// A cube texture of six square faces stacked top to bottom in GL order (+X, −X, +Y, −Y,
    /// +Z, −Z: the array layers Vulkan's cube views take in that order), level 0 only, in one
    /// write.
    fn upload_cube(&self, faces: &crate::scene::texture::TextureImage) -> wgpu::TextureView {
        let side = faces.width;
        self.layers("scene cube map", (side, side, 6), &faces.rgba, true)
    }

    /// A 1x1 texture of one texel (six layers for a cube) to stand in for an image the
    /// renderer lacks.
    fn stand_in(&self, cube: bool, texel: [u8; 4]) -> wgpu::TextureView {
        let layers = if cube { 6 } else { 1 };
        let texels = texel.repeat(layers as usize);
        self.layers("neutral", (1, 1, layers), &texels, cube)
    }

    /// An RGBA8 texture of `layers` images of `w` x `h`, one level, written in one copy from
    /// `rgba` (the layers one after the other); viewed as a cube when `cube`, else as 2D.
    fn layers(
        &self,
        label: &str,
        (w, h, layers): (u32, u32, u32),
        rgba: &[u8],
        cube: bool,
    ) -> wgpu::TextureView {
        let size = wgpu::Extent3d {
            width: w,
            height: h,
            depth_or_array_layers: layers,
        };
        let texture = self.device.create_texture(&wgpu::TextureDescriptor {
            label: Some(label),
            size,
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: wgpu::TextureFormat::Rgba8Unorm,
            usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
            view_formats: &[],
        });
        self.queue.write_texture(
            texture.as_image_copy(),
            rgba,
            wgpu::TexelCopyBufferLayout {
                offset: 0,
                bytes_per_row: Some(4 * w),
                rows_per_image: Some(h),
            },
            size,
        );
        texture.create_view(&wgpu::TextureViewDescriptor {
            dimension: Some(if cube {
                wgpu::TextureViewDimension::Cube
            } else {
                wgpu::TextureViewDimension::D2
            }),
            ..Default::default()
        })
    }

    /// The mesh's vertex buffer (position then normal, 3 floats each) and index buffer.
    fn mesh_buffers(&self, mesh: &crate::scene::Mesh) -> (wgpu::Buffer, wgpu::Buffer) {
        let vertices = interleaved(mesh);
        (
            create_init(
                &self.device,
                &self.queue,
                bytemuck::cast_slice(&vertices),
                wgpu::BufferUsages::VERTEX,
            ),
            create_init(
                &self.device,
                &self.queue,
                bytemuck::cast_slice(&mesh.indices),
                wgpu::BufferUsages::INDEX,
            ),
        )
    }

    /// Points a prepared program at another scene it can draw without a new pipeline (the same
    /// size and depth test, the same uniform layout): rewrites its uniforms, and its mesh when the
    /// scene's differs, keeping the pipeline, targets and readback buffer, so a batch of scenes
    /// does not allocate and fault in fresh device memory for each. `false`, with nothing
    /// changed, when the scene needs a new [`Prepared`].
    pub fn retarget(&self, p: &mut Prepared, bound: &Bound, scene: &Scene) -> bool {
        if (scene.render.width, scene.render.height) != (p.width, p.height)
            || scene.render.depth_test != p.depth_test
            || bound.buffers.len() != p.uniforms.len()
            || bound.resources.len() != p.resources.len()
            || bound
                .resources
                .iter()
                .zip(&p.resources)
                .any(|(a, b)| (a.group, a.binding) != (b.group, b.binding) || a.kind != b.kind)
        {
            return false;
        }
        let mut targets = Vec::with_capacity(bound.buffers.len());
        for b in &bound.buffers {
            match p.uniforms.iter().find(|(g, bi, buf)| {
                *g == b.group && *bi == b.binding && buf.size() == b.data.len().max(16) as u64
            }) {
                Some((_, _, buf)) => targets.push((buf, &b.data)),
                None => return false,
            }
        }
        let _turn = self.gate.lock().unwrap_or_else(|e| e.into_inner());
        for (buf, data) in targets {
            self.queue.write_buffer(buf, 0, data);
        }
        if scene.object.mesh != p.mesh_source {
            (p.vertex_buffer, p.index_buffer) = self.mesh_buffers(&scene.mesh);
            p.index_count = scene.mesh.indices.len() as u32;
            p.mesh_source = scene.object.mesh.clone();
        }
        true
    }

    /// Draws a prepared program and reads both targets back.
    pub fn draw(&self, p: &Prepared, scene: &Scene) -> Result<Frame, RenderError> {
        let _turn = self.gate.lock().unwrap_or_else(|e| e.into_inner());
        let start = Instant::now();
        let device = &self.device;
        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let bg = scene.render.background;
        let mut encoder = device.create_command_encoder(&Default::default());
        {
            let views: Vec<wgpu::TextureView> = p
                .colors
                .iter()
                .map(|t| t.create_view(&Default::default()))
                .collect();
            let attachments: Vec<Option<wgpu::RenderPassColorAttachment>> = views
                .iter()
                .map(|view| {
                    Some(wgpu::RenderPassColorAttachment {
                        view,
                        depth_slice: None,
                        resolve_target: None,
                        ops: wgpu::Operations {
                            load: wgpu::LoadOp::Clear(wgpu::Color {
                                r: bg.x as f64,
                                g: bg.y as f64,
                                b: bg.z as f64,
                                a: 1.0,
                            }),
                            store: wgpu::StoreOp::Store,
                        },
                    })
                })
                .collect();
            let depth_view = p.depth.create_view(&Default::default());
            let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: None,
                color_attachments: &attachments,
                depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                    view: &depth_view,
                    depth_ops: Some(wgpu::Operations {
                        load: wgpu::LoadOp::Clear(1.0),
                        store: wgpu::StoreOp::Store,
                    }),
                    stencil_ops: None,
                }),
                timestamp_writes: None,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            pass.set_pipeline(&p.pipeline);
            for (i, g) in p.groups.iter().enumerate() {
                pass.set_bind_group(i as u32, g, &[]);
            }
            pass.set_vertex_buffer(0, p.vertex_buffer.slice(..));
            if let Some(b) = &p.neutral_buffer {
                pass.set_vertex_buffer(1, b.slice(..));
            }
            pass.set_index_buffer(p.index_buffer.slice(..), wgpu::IndexFormat::Uint32);
            pass.draw_indexed(0..p.index_count, 0, 0..1);
        }
        let size = wgpu::Extent3d {
            width: p.width,
            height: p.height,
            depth_or_array_layers: 1,
        };
        encoder.copy_texture_to_buffer(
            p.colors[0].as_image_copy(),
            wgpu::TexelCopyBufferInfo {
                buffer: &p.readback,
                layout: wgpu::TexelCopyBufferLayout {
                    offset: 0,
                    bytes_per_row: Some(p.color_row),
                    rows_per_image: Some(p.height),
                },
            },
            size,
        );
        encoder.copy_texture_to_buffer(
            wgpu::TexelCopyTextureInfo {
                texture: &p.depth,
                mip_level: 0,
                origin: wgpu::Origin3d::ZERO,
                aspect: wgpu::TextureAspect::DepthOnly,
            },
            wgpu::TexelCopyBufferInfo {
                buffer: &p.readback,
                layout: wgpu::TexelCopyBufferLayout {
                    offset: (p.color_row * p.height) as u64,
                    bytes_per_row: Some(p.depth_row),
                    rows_per_image: Some(p.height),
                },
            },
            size,
        );
        self.queue.submit([encoder.finish()]);
        let slice = p.readback.slice(..);
        slice.map_async(wgpu::MapMode::Read, |_| {});
        device
            .poll(wgpu::PollType::Wait {
                submission_index: None,
                timeout: None,
            })
            .map_err(|e| RenderError::Draw(e.to_string()))?;
        if let Some(e) = pollster::block_on(scope.pop()) {
            return Err(RenderError::Draw(e.to_string()));
        }
        let (w, h) = (p.width as usize, p.height as usize);
        let mut rgba: Vec<[f32; 4]> = Vec::with_capacity(w * h);
        let mut depth: Vec<f32> = Vec::with_capacity(w * h);
        {
            let data = slice
                .get_mapped_range()
                .map_err(|e| RenderError::Draw(e.to_string()))?;
            // Rows are padded to 256 bytes; copy each row's texels straight out of the mapping.
            for y in 0..h {
                let row = &data[y * p.color_row as usize..][..w * 16];
                // The mapping is aligned in practice: one copy per row, not per texel.
                match bytemuck::try_cast_slice::<u8, [f32; 4]>(row) {
                    Ok(texels) => rgba.extend_from_slice(texels),
                    Err(_) => rgba.extend(
                        row.chunks_exact(16)
                            .map(bytemuck::pod_read_unaligned::<[f32; 4]>),
                    ),
                }
            }
            let base = (p.color_row * p.height) as usize;
            for y in 0..h {
                let row = &data[base + y * p.depth_row as usize..][..w * 4];
                match bytemuck::try_cast_slice::<u8, f32>(row) {
                    Ok(texels) if cfg!(target_endian = "little") => depth.extend_from_slice(texels),
                    _ => depth.extend(
                        row.chunks_exact(4)
                            .map(|t| f32::from_le_bytes([t[0], t[1], t[2], t[3]])),
                    ),
                }
            }
        }
        p.readback.unmap();
        if let Some(e) = self.take_errors() {
            return Err(RenderError::Draw(e));
        }
        Ok(Frame {
            width: p.width,
            height: p.height,
            rgba,
            depth,
            draw_time: start.elapsed(),
        })
    }
}

/// A program ready to draw: re-drawing it measures the warm per-frame cost.
pub struct Prepared {
    pipeline: wgpu::RenderPipeline,
    groups: Vec<wgpu::BindGroup>,
    /// The uniform buffers behind `groups`: (group, binding, buffer).
    uniforms: Vec<(u32, u32, wgpu::Buffer)>,
    mesh_source: crate::scene::MeshSource,
    /// The textures and samplers the bind groups hold: a scene with others needs a new one.
    resources: Vec<crate::render::bind::Resource>,
    depth_test: bool,
    vertex_buffer: wgpu::Buffer,
    /// Zeros for inputs the mesh has no data for.
    neutral_buffer: Option<wgpu::Buffer>,
    index_buffer: wgpu::Buffer,
    index_count: u32,
    colors: Vec<wgpu::Texture>,
    depth: wgpu::Texture,
    readback: wgpu::Buffer,
    color_row: u32,
    depth_row: u32,
    width: u32,
    height: u32,
}

/// A texture view or a sampler at (group, binding).
type ResourceView = (u32, u32, Option<wgpu::TextureView>, Option<wgpu::Sampler>);

/// Bind group layouts, bind groups, and the uniform buffers as (group, binding, buffer).
type BindGroups = (
    Vec<wgpu::BindGroupLayout>,
    Vec<wgpu::BindGroup>,
    Vec<(u32, u32, wgpu::Buffer)>,
);

/// A scene sampler as wgpu's: GL_LINEAR_MIPMAP_LINEAR (or NEAREST_MIPMAP_NEAREST); a texture
/// without mipmaps has level 0 alone, so this is level 0 there.
fn sampler(device: &wgpu::Device, s: &crate::scene::texture::Sampling) -> wgpu::Sampler {
    use crate::scene::texture::{Filter, Wrap};
    let address = match s.wrap {
        Wrap::Repeat => wgpu::AddressMode::Repeat,
        Wrap::Clamp => wgpu::AddressMode::ClampToEdge,
    };
    let filter = match s.filter {
        Filter::Linear => wgpu::FilterMode::Linear,
        Filter::Nearest => wgpu::FilterMode::Nearest,
    };
    device.create_sampler(&wgpu::SamplerDescriptor {
        address_mode_u: address,
        address_mode_v: address,
        mag_filter: filter,
        min_filter: filter,
        mipmap_filter: match s.filter {
            Filter::Linear => wgpu::MipmapFilterMode::Linear,
            Filter::Nearest => wgpu::MipmapFilterMode::Nearest,
        },
        ..Default::default()
    })
}

/// The layout entries of bind group `g`: its uniform buffers, then its textures and samplers.
fn layout_entries(bound: &Bound, g: u32) -> Vec<wgpu::BindGroupLayoutEntry> {
    let mut entries: Vec<_> = bound
        .buffers
        .iter()
        .filter(|b| b.group == g)
        .map(|b| wgpu::BindGroupLayoutEntry {
            binding: b.binding,
            visibility: wgpu::ShaderStages::VERTEX | wgpu::ShaderStages::FRAGMENT,
            ty: wgpu::BindingType::Buffer {
                ty: wgpu::BufferBindingType::Uniform,
                has_dynamic_offset: false,
                min_binding_size: None,
            },
            count: None,
        })
        .collect();
    entries.extend(bound.resources.iter().filter(|r| r.group == g).map(|r| {
        wgpu::BindGroupLayoutEntry {
            binding: r.binding,
            visibility: wgpu::ShaderStages::VERTEX | wgpu::ShaderStages::FRAGMENT,
            ty: match &r.kind {
                ResourceKind::Sampler(_) => {
                    wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Filtering)
                }
                kind => wgpu::BindingType::Texture {
                    sample_type: wgpu::TextureSampleType::Float { filterable: true },
                    view_dimension: if matches!(
                        kind,
                        ResourceKind::TextureCube(_) | ResourceKind::CubeMap(_)
                    ) {
                        wgpu::TextureViewDimension::Cube
                    } else {
                        wgpu::TextureViewDimension::D2
                    },
                    multisampled: false,
                },
            },
            count: None,
        }
    }));
    entries
}

/// The vertex attributes `bound`'s inputs read from the mesh's interleaved buffer, and those
/// the mesh has no data for, which read one zero (or white) vertex with stride 0.
fn vertex_attributes(bound: &Bound) -> (Vec<wgpu::VertexAttribute>, Vec<wgpu::VertexAttribute>) {
    let attributes: Vec<wgpu::VertexAttribute> = bound
        .vertex_inputs
        .iter()
        .filter(|vi| vi.attribute != Attribute::Neutral)
        .map(|vi| wgpu::VertexAttribute {
            format: match vi.attribute {
                Attribute::TexCoord => wgpu::VertexFormat::Float32x2,
                _ => wgpu::VertexFormat::Float32x3,
            },
            offset: match vi.attribute {
                Attribute::Normal => 12,
                Attribute::TexCoord => 24,
                _ => 0,
            },
            shader_location: vi.location,
        })
        .collect();
    // Inputs the mesh has no data for read one zero vertex (stride 0).
    let neutral_attributes: Vec<wgpu::VertexAttribute> = bound
        .vertex_inputs
        .iter()
        .filter(|vi| vi.attribute == Attribute::Neutral)
        .map(|vi| wgpu::VertexAttribute {
            format: match vi.components {
                2 => wgpu::VertexFormat::Float32x2,
                3 => wgpu::VertexFormat::Float32x3,
                _ => wgpu::VertexFormat::Float32x4,
            },
            // Zeros at 0, ones (white, for a vertex colour) at 16.
            offset: if vi.white { 16 } else { 0 },
            shader_location: vi.location,
        })
        .collect();
    (attributes, neutral_attributes)
}

/// The frame's render targets (one RGBA32F colour texture per fragment output and a depth
/// texture) and the buffer they are read back into, rows padded to wgpu's alignment.
struct Targets {
    colors: Vec<wgpu::Texture>,
    depth: wgpu::Texture,
    readback: wgpu::Buffer,
    color_row: u32,
    depth_row: u32,
}

impl Targets {
    fn new(device: &wgpu::Device, w: u32, h: u32, color_count: usize) -> Targets {
        // A w x h render target that is copied out after the draw.
        let target = |label, format| {
            device.create_texture(&wgpu::TextureDescriptor {
                label: Some(label),
                size: wgpu::Extent3d {
                    width: w,
                    height: h,
                    depth_or_array_layers: 1,
                },
                mip_level_count: 1,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D2,
                format,
                usage: wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
                view_formats: &[],
            })
        };
        let colors: Vec<wgpu::Texture> = (0..color_count)
            .map(|_| target("color", wgpu::TextureFormat::Rgba32Float))
            .collect();
        let depth = target("depth", wgpu::TextureFormat::Depth32Float);
        let color_row = padded_row(w * 16);
        let depth_row = padded_row(w * 4);
        let readback = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("readback"),
            size: (color_row * h + depth_row * h) as u64,
            usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
            mapped_at_creation: false,
        });
        Targets {
            colors,
            depth,
            readback,
            color_row,
            depth_row,
        }
    }
}

/// One interleaved vertex buffer's contents: position and normal (3 floats each), then the
/// texture coordinate (2 floats; zeros where the mesh has none).
fn interleaved(mesh: &crate::scene::Mesh) -> Vec<f32> {
    let mut vertices: Vec<f32> = Vec::with_capacity(mesh.positions.len() * 8);
    for (i, (p, n)) in mesh.positions.iter().zip(&mesh.normals).enumerate() {
        vertices.extend_from_slice(p);
        vertices.extend_from_slice(n);
        vertices.extend_from_slice(mesh.uvs.get(i).unwrap_or(&[0.0, 0.0]));
    }
    vertices
}

fn padded_row(bytes: u32) -> u32 {
    bytes.div_ceil(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT) * wgpu::COPY_BYTES_PER_ROW_ALIGNMENT
}

fn create_init(
    device: &wgpu::Device,
    queue: &wgpu::Queue,
    data: &[u8],
    usage: wgpu::BufferUsages,
) -> wgpu::Buffer {
    let buf = device.create_buffer(&wgpu::BufferDescriptor {
        label: None,
        size: (data.len() as u64).max(4).div_ceil(4) * 4,
        usage: usage | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    queue.write_buffer(&buf, 0, data);
    buf
}
