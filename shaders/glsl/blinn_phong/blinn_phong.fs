#version 330 core

in vec3 iPosView;
in vec3 iNormalView;

uniform mat4 viewMatrix;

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

out vec4 FragColor;

// pow(x, 0) is 1 for every x, as the lecture's max(0, cos)^n is; GLSL leaves pow(0, 0)
// undefined (lavapipe returns 0) and real MTL files contain `Ns 0`, so say it explicitly.
float SpecPow(float x, float n)
{
    return n == 0.0 ? 1.0 : pow(x, n);
}

vec3 Diffuse(vec3 Kd, vec3 I, vec3 N, vec3 lightDir)
{
    return Kd * I * max(0.0, dot(N, lightDir));
}

vec3 Specular(vec3 Ks, vec3 I, vec3 N, vec3 lightDir, vec3 viewDir, float Ns)
{
    // H = normalize(L + V) is undefined when L = -V (the light straight behind the point, seen
    // from the eye); the lecture's N.H term is then 0, as in the f64 reference.
    vec3 h = lightDir + viewDir;
    float hh = dot(h, h);
    float NdotH = hh > 0.0 ? max(0.0, dot(N, h)) * inversesqrt(hh) : 0.0;
    return Ks * I * SpecPow(NdotH, Ns);
}

void main()
{
    // Interpolated normals are no longer unit length.
    vec3 N = normalize(iNormalView);
    vec3 V = normalize(-iPosView);

    vec3 color = Ka * ambientLight;

    // Directional light.
    vec3 L = normalize((viewMatrix * vec4(-dirLightDir, 0.0)).xyz);
    color += Diffuse(Kd, dirLightRadiance, N, L) + Specular(Ks, dirLightRadiance, N, L, V, Ns);

    // Point light, with 1/d^2 attenuation.
    vec4 tmpPos = viewMatrix * vec4(pointLightPos, 1.0);
    vec3 lightPos = tmpPos.xyz / tmpPos.w;
    // 1/d^2 grows without bound at the light: floor d^2 at 1e-4 as Filament does, and take
    // L = N where the light sits exactly on the point (normalize(0) is NaN).
    vec3 toLight = lightPos - iPosView;
    float d2 = dot(toLight, toLight);
    L = d2 > 0.0 ? toLight * inversesqrt(d2) : N;
    vec3 radiance = pointLightIntensity / max(d2, 1e-4);
    color += Diffuse(Kd, radiance, N, L) + Specular(Ks, radiance, N, L, V, Ns);

    FragColor = vec4(color, 1.0);
}
