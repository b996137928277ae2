// Gouraud shading with the Blinn-Phong specular term.
// The same math as shaders/glsl/gouraud_blinn_phong, in WGSL. Lighting in view space, as the lecture does.
// Uniform members carry the course's names, so the default binding profile binds them.

struct Uniforms {
    worldMatrix: mat4x4<f32>,
    viewMatrix: mat4x4<f32>,
    normalMatrix: mat4x4<f32>,
    MVP: mat4x4<f32>,
    Ka: vec3<f32>,
    Kd: vec3<f32>,
    Ks: vec3<f32>,
    Ns: f32,
    ambientLight: vec3<f32>,
    dirLightDir: vec3<f32>,
    dirLightRadiance: vec3<f32>,
    pointLightPos: vec3<f32>,
    pointLightIntensity: vec3<f32>,
}

@group(0) @binding(0) var<uniform> u: Uniforms;

// pow(x, 0) is 1 for every x, as the lecture's max(0, cos)^n is; pow(0, 0) is undefined on GPUs
// (exp2(0 * log2(0)) is NaN; lavapipe returns 0) and real MTL files contain `Ns 0`.
fn spec_pow(x: f32, n: f32) -> f32 {
    if n == 0.0 {
        return 1.0;
    }
    return pow(x, n);
}

fn diffuse(kd: vec3<f32>, i: vec3<f32>, n: vec3<f32>, l: vec3<f32>) -> vec3<f32> {
    return kd * i * max(0.0, dot(n, l));
}

fn specular(ks: vec3<f32>, i: vec3<f32>, n: vec3<f32>, l: vec3<f32>, v: vec3<f32>, ns: f32) -> vec3<f32> {
    // H = normalize(L + V) is undefined when L = -V (the light straight behind the point, seen
    // from the eye); the lecture's N.H term is then 0, as in the f64 reference.
    let h = l + v;
    let hh = dot(h, h);
    var n_dot_h = 0.0;
    if hh > 0.0 {
        n_dot_h = max(0.0, dot(n, h)) * inverseSqrt(hh);
    }
    return ks * i * spec_pow(n_dot_h, ns);
}

// The unit direction to a light, or the normal where the light sits on the point.
fn to_light_dir(to_light: vec3<f32>, n: vec3<f32>) -> vec3<f32> {
    let d2 = dot(to_light, to_light);
    if d2 > 0.0 {
        return to_light * inverseSqrt(d2);
    }
    return n;
}

// Ambient + directional + point light at a view-space point with unit normal n.
fn shade(p: vec3<f32>, n: vec3<f32>) -> vec3<f32> {
    let v = normalize(-p);
    var color = u.Ka * u.ambientLight;
    var l = normalize((u.viewMatrix * vec4<f32>(-u.dirLightDir, 0.0)).xyz);
    color += diffuse(u.Kd, u.dirLightRadiance, n, l) + specular(u.Ks, u.dirLightRadiance, n, l, v, u.Ns);
    let lp4 = u.viewMatrix * vec4<f32>(u.pointLightPos, 1.0);
    let lp = lp4.xyz / lp4.w;
    // 1/d^2 grows without bound at the light: floor d^2 at 1e-4 as Filament does, and take
    // L = N where the light sits exactly on the point (normalize(0) is NaN).
    l = to_light_dir(lp - p, n);
    let radiance = u.pointLightIntensity / max(dot(lp - p, lp - p), 1e-4);
    color += diffuse(u.Kd, radiance, n, l) + specular(u.Ks, radiance, n, l, v, u.Ns);
    return color;
}

struct VsOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) color: vec3<f32>,
}

@vertex
fn vs_main(@location(0) position: vec3<f32>, @location(1) normal: vec3<f32>) -> VsOut {
    var out: VsOut;
    out.clip = u.MVP * vec4<f32>(position, 1.0);
    let p4 = u.viewMatrix * u.worldMatrix * vec4<f32>(position, 1.0);
    let n = normalize((u.normalMatrix * vec4<f32>(normal, 0.0)).xyz);
    out.color = shade(p4.xyz / p4.w, n);
    return out;
}

@fragment
fn fs_main(in: VsOut) -> @location(0) vec4<f32> {
    return vec4<f32>(in.color, 1.0);
}
