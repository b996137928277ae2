//! Render speed, side by side in one process: `cargo bench --bench render [-- RUNS]`.
//!
//! 1. shadecheck's warm render + readback at 512x512 (the reference Phong shader on the lecture's
//!    sphere) against a bare wgpu draw of the same mesh with the same shader, written here with
//!    nothing but wgpu: one colour target, its readback copied out of the mapping, no depth
//!    readback, no conversion.
//! 2. The f64 reference (ray-sphere per pixel, rayon) against the warm lavapipe render.
//!
//! Prints medians and ratios. Not a test: timings depend on the machine.

use std::borrow::Cow;
use std::time::{Duration, Instant};

use shadecheck::diagnostics::SourceDb;
use shadecheck::front;
use shadecheck::reference::{self, Model};
use shadecheck::render::{self, Profile, Renderer};
use shadecheck::scene::Scene;
use shadecheck::source::{self, LoadOptions};

fn median(mut v: Vec<Duration>) -> Duration {
    v.sort();
    v[v.len() / 2]
}

fn time(runs: usize, mut f: impl FnMut()) -> Duration {
    f(); // warm up
    median(
        (0..runs)
            .map(|_| {
                let t = Instant::now();
                f();
                t.elapsed()
            })
            .collect(),
    )
}

/// The minimal draw: same WGSL program, same mesh and uniforms, Rgba32Float target, readback.
struct Bare {
    device: wgpu::Device,
    queue: wgpu::Queue,
    pipeline: wgpu::RenderPipeline,
    group: wgpu::BindGroup,
    vertices: wgpu::Buffer,
    indices: wgpu::Buffer,
    count: u32,
    target: wgpu::Texture,
    depth: wgpu::Texture,
    readback: wgpu::Buffer,
}

impl Bare {
    fn new(module: naga::Module, uniforms: &[u8], scene: &Scene) -> Bare {
        let instance =
            wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env());
        let adapter =
            pollster::block_on(instance.request_adapter(&Default::default())).expect("adapter");
        let (device, queue) =
            pollster::block_on(adapter.request_device(&Default::default())).expect("device");
        let shader = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: None,
            source: wgpu::ShaderSource::Naga(Cow::Owned(module)),
        });
        let ubo = device.create_buffer(&wgpu::BufferDescriptor {
            label: None,
            size: uniforms.len() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        queue.write_buffer(&ubo, 0, uniforms);
        let pipeline = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: None,
            layout: None,
            vertex: wgpu::VertexState {
                module: &shader,
                entry_point: Some("vs_main"),
                compilation_options: Default::default(),
                buffers: &[Some(wgpu::VertexBufferLayout {
                    array_stride: 24,
                    step_mode: wgpu::VertexStepMode::Vertex,
                    attributes: &wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3],
                })],
            },
            primitive: Default::default(),
            depth_stencil: Some(wgpu::DepthStencilState {
                format: wgpu::TextureFormat::Depth32Float,
                depth_write_enabled: Some(true),
                depth_compare: Some(wgpu::CompareFunction::Less),
                stencil: Default::default(),
                bias: Default::default(),
            }),
            multisample: Default::default(),
            fragment: Some(wgpu::FragmentState {
                module: &shader,
                entry_point: Some("fs_main"),
                compilation_options: Default::default(),
                targets: &[Some(wgpu::TextureFormat::Rgba32Float.into())],
            }),
            multiview_mask: None,
            cache: None,
        });
        let group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: None,
            layout: &pipeline.get_bind_group_layout(0),
            entries: &[wgpu::BindGroupEntry {
                binding: 0,
                resource: ubo.as_entire_binding(),
            }],
        });
        let mesh = &scene.mesh;
        let verts: Vec<f32> = mesh
            .positions
            .iter()
            .zip(&mesh.normals)
            .flat_map(|(p, n)| [p[0], p[1], p[2], n[0], n[1], n[2]])
            .collect();
        let buffer = |data: &[u8], usage| {
            let b = device.create_buffer(&wgpu::BufferDescriptor {
                label: None,
                size: data.len() as u64,
                usage: usage | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            });
            queue.write_buffer(&b, 0, data);
            b
        };
        let vertices = buffer(bytemuck::cast_slice(&verts), wgpu::BufferUsages::VERTEX);
        let indices = buffer(
            bytemuck::cast_slice(&mesh.indices),
            wgpu::BufferUsages::INDEX,
        );
        let size = wgpu::Extent3d {
            width: scene.render.width,
            height: scene.render.height,
            depth_or_array_layers: 1,
        };
        let tex = |format| {
            device.create_texture(&wgpu::TextureDescriptor {
                label: None,
                size,
                mip_level_count: 1,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D2,
                format,
                usage: wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
                view_formats: &[],
            })
        };
        let target = tex(wgpu::TextureFormat::Rgba32Float);
        let depth = tex(wgpu::TextureFormat::Depth32Float);
        let readback = device.create_buffer(&wgpu::BufferDescriptor {
            label: None,
            size: (scene.render.width * 16 * scene.render.height) as u64,
            usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
            mapped_at_creation: false,
        });
        Bare {
            device,
            queue,
            pipeline,
            group,
            vertices,
            indices,
            count: mesh.indices.len() as u32,
            target,
            depth,
            readback,
        }
    }

    fn draw(&self, width: u32, height: u32) -> f32 {
        let mut enc = self.device.create_command_encoder(&Default::default());
        {
            let view = self.target.create_view(&Default::default());
            let depth_view = self.depth.create_view(&Default::default());
            let mut pass = enc.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: None,
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view: &view,
                    depth_slice: None,
                    resolve_target: None,
                    ops: wgpu::Operations {
                        load: wgpu::LoadOp::Clear(wgpu::Color::BLACK),
                        store: wgpu::StoreOp::Store,
                    },
                })],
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
            pass.set_pipeline(&self.pipeline);
            pass.set_bind_group(0, &self.group, &[]);
            pass.set_vertex_buffer(0, self.vertices.slice(..));
            pass.set_index_buffer(self.indices.slice(..), wgpu::IndexFormat::Uint32);
            pass.draw_indexed(0..self.count, 0, 0..1);
        }
        enc.copy_texture_to_buffer(
            self.target.as_image_copy(),
            wgpu::TexelCopyBufferInfo {
                buffer: &self.readback,
                layout: wgpu::TexelCopyBufferLayout {
                    offset: 0,
                    bytes_per_row: Some(width * 16),
                    rows_per_image: Some(height),
                },
            },
            wgpu::Extent3d {
                width,
                height,
                depth_or_array_layers: 1,
            },
        );
        self.queue.submit([enc.finish()]);
        let slice = self.readback.slice(..);
        slice.map_async(wgpu::MapMode::Read, |_| {});
        self.device
            .poll(wgpu::PollType::Wait {
                submission_index: None,
                timeout: None,
            })
            .unwrap();
        // A readback hands the pixels to the CPU: one copy out of the mapping.
        let pixels: Vec<u8> = slice.get_mapped_range().unwrap().to_vec();
        self.readback.unmap();
        f32::from_le_bytes([pixels[0], pixels[1], pixels[2], pixels[3]])
    }
}

fn main() {
    let runs: usize = std::env::args()
        .skip(1)
        .find_map(|a| a.parse().ok())
        .unwrap_or(30);
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut db = SourceDb::new();
    let (programs, _) = source::load_programs(
        &mut db,
        &[root.join("shaders/wgsl/phong.wgsl")],
        &LoadOptions::default(),
    );
    let (program, _) = front::build(&db, &programs[0]);
    let program = program.expect("phong.wgsl builds");
    let scene = Scene::default();
    let renderer = Renderer::shared().expect("adapter");
    let bound = render::bind(&program, &scene, &Profile::default()).expect("binds");
    let prepared = renderer.prepare(&bound, &scene).expect("pipeline");
    let ours = time(runs, || {
        let f = renderer.draw(&prepared, &scene).expect("draw");
        std::hint::black_box(f.rgba[0]);
    });
    let bare = Bare::new(
        program.units[0].module.clone(),
        &bound.buffers[0].data,
        &scene,
    );
    let baseline = time(runs, || {
        std::hint::black_box(bare.draw(scene.render.width, scene.render.height));
    });
    let reference = time(runs.min(15), || {
        std::hint::black_box(reference::render_reference(&scene, Model::Phong).unwrap());
    });
    println!(
        "adapter: {} ({})",
        renderer.info.name, renderer.info.backend
    );
    println!("512x512, sphere 32x32, {runs} runs, medians:");
    println!(
        "  shadecheck warm render + readback (colour + depth): {:8.2} ms",
        ours.as_secs_f64() * 1e3
    );
    println!(
        "  bare wgpu draw + colour readback (baseline):        {:8.2} ms",
        baseline.as_secs_f64() * 1e3
    );
    println!(
        "  f64 reference (ray-sphere, rayon):                  {:8.2} ms",
        reference.as_secs_f64() * 1e3
    );
    println!(
        "ratio render / bare wgpu: {:.2}x (target <= 1.3x)",
        ours.as_secs_f64() / baseline.as_secs_f64()
    );
    println!(
        "ratio reference / render: {:.2}x (target <= 2x)",
        reference.as_secs_f64() / ours.as_secs_f64()
    );
}
