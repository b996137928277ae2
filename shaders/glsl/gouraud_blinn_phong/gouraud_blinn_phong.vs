#version 330 core
// Gouraud shading (lighting per vertex, in view space), as the lecture's demo program.

layout (location = 0) in vec3 Position;
layout (location = 1) in vec3 Normal;

// Transformation matrices.
uniform mat4 worldMatrix;
uniform mat4 viewMatrix;
uniform mat4 normalMatrix;
uniform mat4 MVP;

// Material properties.
uniform vec3 Ka;
uniform vec3 Kd;
uniform vec3 Ks;
uniform float Ns;

// Light data.
uniform vec3 ambientLight;
uniform vec3 dirLightDir;
uniform vec3 dirLightRadiance;
uniform vec3 pointLightPos;
uniform vec3 pointLightIntensity;

// Data passed to the fragment shader.
out vec3 iLightingColor;

// pow(x, 0) is 1 for every x, as the lecture's max(0, cos)^n is; GLSL leaves pow(0, 0)
// undefined (lavapipe returns 0) and real MTL files contain `Ns 0`, so say it explicitly.
float SpecPow(float x, float n)
{
    return n == 0.0 ? 1.0 : pow(x, n);
}

vec3 Diffuse(vec3 Kd, vec3 I, vec3 N, vec3 lightDir)
{
    return Kd * I * max(0, dot(N, lightDir));
}

vec3 Specular(vec3 Ks, vec3 I, vec3 N, vec3 lightDir, vec3 viewDir, float Ns)
{
    // Blinn-Phong: H = normalize(L + V), Ls = ks I max(0, N.H)^n.
    // H = normalize(L + V) is undefined when L = -V (the light straight behind the point, seen
    // from the eye); the lecture's N.H term is then 0, as in the f64 reference.
    vec3 h = lightDir + viewDir;
    float hh = dot(h, h);
    float NdotH = hh > 0.0 ? max(0.0, dot(N, h)) * inversesqrt(hh) : 0.0;
    return Ks * I * SpecPow(NdotH, Ns);
}

void main()
{
    gl_Position = MVP * vec4(Position, 1.0);

    // Compute vertex lighting in view space.
    vec4 tmpPos = viewMatrix * worldMatrix * vec4(Position, 1.0);
    vec3 vsPosition = tmpPos.xyz / tmpPos.w;
    vec3 vsNormal = normalize((normalMatrix * vec4(Normal, 0.0)).xyz);
    vec3 vsViewDir = normalize(-vsPosition);

    // Ambient light.
    vec3 ambient = Ka * ambientLight;

    // Directional light.
    vec3 vsLightDir = normalize((viewMatrix * vec4(-dirLightDir, 0.0)).xyz);
    vec3 dirLight = Diffuse(Kd, dirLightRadiance, vsNormal, vsLightDir)
                  + Specular(Ks, dirLightRadiance, vsNormal, vsLightDir, vsViewDir, Ns);

    // Point light, with 1/d^2 attenuation.
    tmpPos = viewMatrix * vec4(pointLightPos, 1.0);
    vec3 vsLightPos = tmpPos.xyz / tmpPos.w;
    // 1/d^2 grows without bound at the light: floor d^2 at 1e-4 as Filament does, and take
    // L = N where the light sits exactly on the vertex (normalize(0) is NaN).
    vec3 toLight = vsLightPos - vsPosition;
    float d2 = dot(toLight, toLight);
    vsLightDir = d2 > 0.0 ? toLight * inversesqrt(d2) : vsNormal;
    float attenuation = 1.0f / max(d2, 1e-4);
    vec3 radiance = pointLightIntensity * attenuation;
    vec3 pointLight = Diffuse(Kd, radiance, vsNormal, vsLightDir)
                    + Specular(Ks, radiance, vsNormal, vsLightDir, vsViewDir, Ns);

    // Put all lights together.
    iLightingColor = ambient + dirLight + pointLight;
}
