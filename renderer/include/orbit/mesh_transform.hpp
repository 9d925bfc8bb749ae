#pragma once
/**
 * \file mesh_transform.hpp
 * \brief Geometric augmentation of a prepared mesh: smooth changes of a car body's proportions
 * and its left/right mirror image, in the canonical frame and so before the turntable turn: a
 * view of the result at azimuth a is a view of a car whose front faces the camera at a = 0, and
 * the azimuth labels of training pairs stay exact.
 */
#include "orbit/mesh.hpp"

namespace orbit {

/**
 * \brief A smooth deformation of a car body in its canonical frame (front +x, left +y, up +z),
 * optionally followed by its mirror image.
 *
 * The regions are fractions of the mesh's bounding box: u = (x - x_min) / length runs from the
 * rear (0) to the front (1), v = (z - z_min) / height from the ground (0) to the roof (1). Each
 * value is within [-0.5, 0.5]; 0 leaves its region unchanged.
 *  - rear_overhang, wheelbase, front_overhang: relative stretch along the length of the part
 *    behind the rear wheels (u < 0.06, blended out over 0.06..0.12), between the wheels
 *    (0.40 < u < 0.60, blended over 0.32..0.40 and 0.60..0.68) and ahead of the front wheels
 *    (u > 0.94, blended in over 0.88..0.94). The lengthwise map x -> x' has the slope 1 + the
 *    stretch of the region there (smoothstep blends, so it is smooth and monotone); the parts
 *    where typical wheels sit (u about 0.12..0.32 and 0.68..0.88) keep their shape and only move.
 *  - roof: relative stretch of the height above v = 0.65 (blended in from v = 0.5): + raises
 *    the roof line, - lowers it.
 *  - taper: the width shrinks towards the roof, y' = y (1 - taper s(v)) with s a smoothstep from
 *    0 at v = 0.45 to 1 at v = 1 (tumblehome); negative widens the top.
 *  - mirror: y -> -y (the car's left and right swapped), every triangle rewound so that
 *    counter-clockwise stays its front face and normals stay outward.
 *
 * Normals are carried through the map (multiplied by the inverse transpose of its Jacobian and
 * renormalised), so authored creases and smoothing stay as they were; uvs, colours, materials
 * and textures are kept. A deformed mesh is then normalised again like an import (prepare_mesh():
 * centred on its bounding box, a unit bounding sphere) when `normalize` says so; a mirror alone
 * changes neither the box's centre nor the sphere.
 */
struct MeshDeformation {
    float front_overhang = 0.f;
    float rear_overhang = 0.f;
    float wheelbase = 0.f;
    float roof = 0.f;
    float taper = 0.f;
    bool mirror = false;

    /// True when no value moves a vertex (mirror false, every stretch 0).
    bool identity() const;
};

/// Throw ArgumentError unless every value of `deformation` is a finite number within [-0.5, 0.5]
/// (the message names the value: "roof must be within [-0.5, 0.5], got 0.7").
void check_deformation(const MeshDeformation& deformation);

/**
 * \brief Apply `deformation` to a prepared mesh (canonical axes) in place.
 *
 * check_deformation() first; an identity deformation leaves every byte as it was. With
 * `normalize` a deformed mesh is centred and scaled to the unit bounding sphere again.
 * Throws ArgumentError for a bad deformation, RenderError when the result is degenerate.
 */
void deform_mesh(MeshData& mesh, const MeshDeformation& deformation, bool normalize = true);

}  // namespace orbit
