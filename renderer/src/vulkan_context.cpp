#include "gazecast/renderer/vulkan_context.hpp"

#include <algorithm>
#include <cstring>
#include <optional>
#include <utility>

#include "gazecast/common/log.hpp"

namespace gazecast::renderer {

const char* vk_result_name(VkResult r) {
  switch (r) {
#define GAZECAST_VK_CASE(x) \
  case x: return #x;
    GAZECAST_VK_CASE(VK_SUCCESS)
    GAZECAST_VK_CASE(VK_NOT_READY)
    GAZECAST_VK_CASE(VK_TIMEOUT)
    GAZECAST_VK_CASE(VK_INCOMPLETE)
    GAZECAST_VK_CASE(VK_SUBOPTIMAL_KHR)
    GAZECAST_VK_CASE(VK_ERROR_OUT_OF_HOST_MEMORY)
    GAZECAST_VK_CASE(VK_ERROR_OUT_OF_DEVICE_MEMORY)
    GAZECAST_VK_CASE(VK_ERROR_INITIALIZATION_FAILED)
    GAZECAST_VK_CASE(VK_ERROR_DEVICE_LOST)
    GAZECAST_VK_CASE(VK_ERROR_MEMORY_MAP_FAILED)
    GAZECAST_VK_CASE(VK_ERROR_LAYER_NOT_PRESENT)
    GAZECAST_VK_CASE(VK_ERROR_EXTENSION_NOT_PRESENT)
    GAZECAST_VK_CASE(VK_ERROR_FEATURE_NOT_PRESENT)
    GAZECAST_VK_CASE(VK_ERROR_INCOMPATIBLE_DRIVER)
    GAZECAST_VK_CASE(VK_ERROR_TOO_MANY_OBJECTS)
    GAZECAST_VK_CASE(VK_ERROR_FORMAT_NOT_SUPPORTED)
    GAZECAST_VK_CASE(VK_ERROR_SURFACE_LOST_KHR)
    GAZECAST_VK_CASE(VK_ERROR_NATIVE_WINDOW_IN_USE_KHR)
    GAZECAST_VK_CASE(VK_ERROR_OUT_OF_DATE_KHR)
#undef GAZECAST_VK_CASE
    default: return "VK_ERROR_(unknown)";
  }
}

Error vk_error(const std::string& what, VkResult r) {
  return Error{what + " failed: " + vk_result_name(r) + " (" + std::to_string(static_cast<int>(r)) + ")"};
}

namespace {

VKAPI_ATTR VkBool32 VKAPI_CALL debug_callback(VkDebugUtilsMessageSeverityFlagBitsEXT severity,
                                              VkDebugUtilsMessageTypeFlagsEXT /*types*/,
                                              const VkDebugUtilsMessengerCallbackDataEXT* data, void* /*user*/) {
  const char* msg = data && data->pMessage ? data->pMessage : "(no message)";
  if (severity & VK_DEBUG_UTILS_MESSAGE_SEVERITY_ERROR_BIT_EXT) {
    log::error("vulkan: ", msg);
  } else if (severity & VK_DEBUG_UTILS_MESSAGE_SEVERITY_WARNING_BIT_EXT) {
    log::warn("vulkan: ", msg);
  } else if (severity & VK_DEBUG_UTILS_MESSAGE_SEVERITY_INFO_BIT_EXT) {
    log::debug("vulkan: ", msg);
  } else {
    log::debug("vulkan: ", msg);
  }
  return VK_FALSE;
}

bool has_layer(const char* name) {
  std::uint32_t n = 0;
  vkEnumerateInstanceLayerProperties(&n, nullptr);
  std::vector<VkLayerProperties> layers(n);
  vkEnumerateInstanceLayerProperties(&n, layers.data());
  return std::any_of(layers.begin(), layers.end(), [&](const auto& l) { return std::strcmp(l.layerName, name) == 0; });
}

bool has_instance_extension(const char* name) {
  std::uint32_t n = 0;
  vkEnumerateInstanceExtensionProperties(nullptr, &n, nullptr);
  std::vector<VkExtensionProperties> exts(n);
  vkEnumerateInstanceExtensionProperties(nullptr, &n, exts.data());
  return std::any_of(exts.begin(), exts.end(), [&](const auto& e) { return std::strcmp(e.extensionName, name) == 0; });
}

bool has_device_extension(VkPhysicalDevice pd, const char* name) {
  std::uint32_t n = 0;
  vkEnumerateDeviceExtensionProperties(pd, nullptr, &n, nullptr);
  std::vector<VkExtensionProperties> exts(n);
  vkEnumerateDeviceExtensionProperties(pd, nullptr, &n, exts.data());
  return std::any_of(exts.begin(), exts.end(), [&](const auto& e) { return std::strcmp(e.extensionName, name) == 0; });
}

const char* type_name(VkPhysicalDeviceType t) {
  switch (t) {
    case VK_PHYSICAL_DEVICE_TYPE_DISCRETE_GPU: return "discrete GPU";
    case VK_PHYSICAL_DEVICE_TYPE_INTEGRATED_GPU: return "integrated GPU";
    case VK_PHYSICAL_DEVICE_TYPE_VIRTUAL_GPU: return "virtual GPU";
    case VK_PHYSICAL_DEVICE_TYPE_CPU: return "CPU";
    default: return "other";
  }
}

int type_score(VkPhysicalDeviceType t) {
  switch (t) {
    case VK_PHYSICAL_DEVICE_TYPE_DISCRETE_GPU: return 4;
    case VK_PHYSICAL_DEVICE_TYPE_INTEGRATED_GPU: return 3;
    case VK_PHYSICAL_DEVICE_TYPE_VIRTUAL_GPU: return 2;
    case VK_PHYSICAL_DEVICE_TYPE_CPU: return 1;
    default: return 0;
  }
}

// The queue family we use: compute + transfer, graphics too when there is one (blits to the
// swapchain need it).
std::optional<std::pair<std::uint32_t, bool>> pick_queue_family(VkPhysicalDevice pd) {
  std::uint32_t n = 0;
  vkGetPhysicalDeviceQueueFamilyProperties(pd, &n, nullptr);
  std::vector<VkQueueFamilyProperties> families(n);
  vkGetPhysicalDeviceQueueFamilyProperties(pd, &n, families.data());
  std::optional<std::pair<std::uint32_t, bool>> compute_only;
  for (std::uint32_t i = 0; i < n; ++i) {
    bool compute = families[i].queueFlags & VK_QUEUE_COMPUTE_BIT;
    bool graphics = families[i].queueFlags & VK_QUEUE_GRAPHICS_BIT;
    if (compute && graphics) return std::make_pair(i, true);
    if (compute && !compute_only) compute_only = std::make_pair(i, false);
  }
  return compute_only;
}

Result<VkInstance> create_instance(const ContextOptions& options, bool& validation, bool& debug_utils) {
  std::vector<const char*> layers;
  std::vector<const char*> extensions;
  for (const auto& e : options.instance_extensions) extensions.push_back(e.c_str());

#ifdef NDEBUG
  bool want_validation = options.validation == Validation::on;
#else
  bool want_validation = options.validation != Validation::off;
#endif
  validation = false;
  if (want_validation) {
    if (has_layer("VK_LAYER_KHRONOS_validation")) {
      layers.push_back("VK_LAYER_KHRONOS_validation");
      validation = true;
    } else if (options.validation == Validation::on) {
      return Error{"validation layers were asked for but VK_LAYER_KHRONOS_validation is not installed "
                   "(Debian package vulkan-validationlayers)"};
    } else {
      log::debug("vulkan: validation layers not installed; running without them");
    }
  }
  debug_utils = has_instance_extension(VK_EXT_DEBUG_UTILS_EXTENSION_NAME);
  if (debug_utils) extensions.push_back(VK_EXT_DEBUG_UTILS_EXTENSION_NAME);
  bool portability = has_instance_extension("VK_KHR_portability_enumeration");
  if (portability) extensions.push_back("VK_KHR_portability_enumeration");

  VkApplicationInfo app{VK_STRUCTURE_TYPE_APPLICATION_INFO};
  app.pApplicationName = "gazecast";
  app.applicationVersion = VK_MAKE_VERSION(0, 1, 0);
  app.pEngineName = "gazecast";
  app.apiVersion = VK_API_VERSION_1_1;

  VkInstanceCreateInfo info{VK_STRUCTURE_TYPE_INSTANCE_CREATE_INFO};
  info.pApplicationInfo = &app;
  info.enabledLayerCount = static_cast<std::uint32_t>(layers.size());
  info.ppEnabledLayerNames = layers.data();
  info.enabledExtensionCount = static_cast<std::uint32_t>(extensions.size());
  info.ppEnabledExtensionNames = extensions.data();
  if (portability) info.flags |= 0x00000001;  // VK_INSTANCE_CREATE_ENUMERATE_PORTABILITY_BIT_KHR
  VkInstance instance = VK_NULL_HANDLE;
  VkResult r = vkCreateInstance(&info, nullptr, &instance);
  if (r != VK_SUCCESS) {
    return vk_error("vkCreateInstance (is a Vulkan driver installed? Debian: mesa-vulkan-drivers)", r);
  }
  return instance;
}

std::vector<VkPhysicalDevice> physical_devices(VkInstance instance) {
  std::uint32_t n = 0;
  vkEnumeratePhysicalDevices(instance, &n, nullptr);
  std::vector<VkPhysicalDevice> devices(n);
  vkEnumeratePhysicalDevices(instance, &n, devices.data());
  devices.resize(n);
  return devices;
}

}  // namespace

Result<std::vector<DeviceInfo>> list_devices() {
  bool validation = false, debug_utils = false;
  ContextOptions quiet;
  quiet.validation = Validation::off;
  auto instance = create_instance(quiet, validation, debug_utils);
  if (!instance) return instance.error();
  std::vector<DeviceInfo> out;
  for (VkPhysicalDevice pd : physical_devices(*instance)) {
    VkPhysicalDeviceProperties p{};
    vkGetPhysicalDeviceProperties(pd, &p);
    out.push_back({p.deviceName, p.deviceType, p.apiVersion});
  }
  vkDestroyInstance(*instance, nullptr);
  if (out.empty()) return Error{"no Vulkan physical device found (install mesa-vulkan-drivers for lavapipe)"};
  return out;
}

Result<VulkanContext> VulkanContext::create(const ContextOptions& options) {
  VulkanContext ctx;
  bool debug_utils = false;
  auto instance = create_instance(options, ctx.validation_, debug_utils);
  if (!instance) return instance.error();
  ctx.instance_ = *instance;

  if (debug_utils) {
    auto create_messenger = reinterpret_cast<PFN_vkCreateDebugUtilsMessengerEXT>(
        vkGetInstanceProcAddr(ctx.instance_, "vkCreateDebugUtilsMessengerEXT"));
    if (create_messenger) {
      VkDebugUtilsMessengerCreateInfoEXT m{VK_STRUCTURE_TYPE_DEBUG_UTILS_MESSENGER_CREATE_INFO_EXT};
      m.messageSeverity = VK_DEBUG_UTILS_MESSAGE_SEVERITY_WARNING_BIT_EXT | VK_DEBUG_UTILS_MESSAGE_SEVERITY_ERROR_BIT_EXT;
      if (log::level() <= log::Level::debug) m.messageSeverity |= VK_DEBUG_UTILS_MESSAGE_SEVERITY_INFO_BIT_EXT;
      m.messageType = VK_DEBUG_UTILS_MESSAGE_TYPE_GENERAL_BIT_EXT | VK_DEBUG_UTILS_MESSAGE_TYPE_VALIDATION_BIT_EXT |
                      VK_DEBUG_UTILS_MESSAGE_TYPE_PERFORMANCE_BIT_EXT;
      m.pfnUserCallback = debug_callback;
      if (create_messenger(ctx.instance_, &m, nullptr, &ctx.messenger_) != VK_SUCCESS) ctx.messenger_ = VK_NULL_HANDLE;
    }
  }

  auto devices = physical_devices(ctx.instance_);
  if (devices.empty()) {
    return Error{"no Vulkan physical device found (install mesa-vulkan-drivers for lavapipe)"};
  }
  // Candidates that have a compute queue (and the swapchain extension when asked for).
  struct Candidate {
    VkPhysicalDevice pd;
    VkPhysicalDeviceProperties props;
    std::uint32_t family;
    bool graphics;
    std::size_t index;
  };
  std::vector<Candidate> candidates;
  std::string seen;
  for (std::size_t i = 0; i < devices.size(); ++i) {
    VkPhysicalDeviceProperties p{};
    vkGetPhysicalDeviceProperties(devices[i], &p);
    seen += std::string(seen.empty() ? "" : ", ") + "[" + std::to_string(i) + "] " + p.deviceName + " (" +
            type_name(p.deviceType) + ")";
    auto family = pick_queue_family(devices[i]);
    if (!family) continue;
    if (options.swapchain && !has_device_extension(devices[i], VK_KHR_SWAPCHAIN_EXTENSION_NAME)) continue;
    candidates.push_back({devices[i], p, family->first, family->second, i});
  }
  const std::string& want = options.device;
  std::optional<Candidate> chosen;
  auto best_of = [&](auto accept) -> std::optional<Candidate> {
    std::optional<Candidate> best;
    for (const auto& c : candidates) {
      if (!accept(c)) continue;
      int score = type_score(c.props.deviceType) * 2 + (c.graphics ? 1 : 0);
      if (!best || score > type_score(best->props.deviceType) * 2 + (best->graphics ? 1 : 0)) best = c;
    }
    return best;
  };
  if (want.empty() || want == "auto") {
    chosen = best_of([](const Candidate&) { return true; });
  } else if (want == "gpu") {
    chosen = best_of([](const Candidate& c) { return c.props.deviceType != VK_PHYSICAL_DEVICE_TYPE_CPU; });
  } else if (want == "cpu" || want == "lavapipe") {
    chosen = best_of([](const Candidate& c) { return c.props.deviceType == VK_PHYSICAL_DEVICE_TYPE_CPU; });
  } else if (std::all_of(want.begin(), want.end(), [](char ch) { return ch >= '0' && ch <= '9'; })) {
    std::size_t idx = std::stoul(want);
    chosen = best_of([&](const Candidate& c) { return c.index == idx; });
  } else {
    chosen = best_of([&](const Candidate& c) { return std::string(c.props.deviceName).find(want) != std::string::npos; });
  }
  if (!chosen) {
    return Error{"no Vulkan device matches --device '" + want + "'" +
                 (options.swapchain ? " with a compute queue and VK_KHR_swapchain" : " with a compute queue") +
                 "; devices: " + seen};
  }
  ctx.physical_ = chosen->pd;
  ctx.properties_ = chosen->props;
  ctx.queue_family_ = chosen->family;
  ctx.queue_graphics_ = chosen->graphics;
  ctx.info_ = {chosen->props.deviceName, chosen->props.deviceType, chosen->props.apiVersion};
  {
    std::uint32_t n = 0;
    vkGetPhysicalDeviceQueueFamilyProperties(ctx.physical_, &n, nullptr);
    std::vector<VkQueueFamilyProperties> families(n);
    vkGetPhysicalDeviceQueueFamilyProperties(ctx.physical_, &n, families.data());
    ctx.timestamp_bits_ = families[ctx.queue_family_].timestampValidBits;
  }

  float priority = 1.0f;
  VkDeviceQueueCreateInfo q{VK_STRUCTURE_TYPE_DEVICE_QUEUE_CREATE_INFO};
  q.queueFamilyIndex = ctx.queue_family_;
  q.queueCount = 1;
  q.pQueuePriorities = &priority;
  std::vector<const char*> dev_ext;
  if (options.swapchain) dev_ext.push_back(VK_KHR_SWAPCHAIN_EXTENSION_NAME);
  if (has_device_extension(ctx.physical_, "VK_KHR_portability_subset")) dev_ext.push_back("VK_KHR_portability_subset");
  VkDeviceCreateInfo d{VK_STRUCTURE_TYPE_DEVICE_CREATE_INFO};
  d.queueCreateInfoCount = 1;
  d.pQueueCreateInfos = &q;
  d.enabledExtensionCount = static_cast<std::uint32_t>(dev_ext.size());
  d.ppEnabledExtensionNames = dev_ext.data();
  VkResult r = vkCreateDevice(ctx.physical_, &d, nullptr, &ctx.device_);
  if (r != VK_SUCCESS) return vk_error(std::string("vkCreateDevice on ") + ctx.info_.name, r);
  vkGetDeviceQueue(ctx.device_, ctx.queue_family_, 0, &ctx.queue_);

  VkCommandPoolCreateInfo pool{VK_STRUCTURE_TYPE_COMMAND_POOL_CREATE_INFO};
  pool.flags = VK_COMMAND_POOL_CREATE_RESET_COMMAND_BUFFER_BIT;
  pool.queueFamilyIndex = ctx.queue_family_;
  r = vkCreateCommandPool(ctx.device_, &pool, nullptr, &ctx.pool_);
  if (r != VK_SUCCESS) return vk_error("vkCreateCommandPool", r);

  log::info("vulkan: using ", ctx.info_.name, " (", type_name(ctx.info_.type), ", Vulkan ",
            VK_VERSION_MAJOR(ctx.info_.api_version), ".", VK_VERSION_MINOR(ctx.info_.api_version),
            ctx.validation_ ? ", validation on" : "", ")");
  return ctx;
}

VulkanContext::VulkanContext(VulkanContext&& o) noexcept { *this = std::move(o); }

VulkanContext& VulkanContext::operator=(VulkanContext&& o) noexcept {
  if (this != &o) {
    destroy();
    instance_ = std::exchange(o.instance_, VK_NULL_HANDLE);
    messenger_ = std::exchange(o.messenger_, VK_NULL_HANDLE);
    physical_ = std::exchange(o.physical_, VK_NULL_HANDLE);
    device_ = std::exchange(o.device_, VK_NULL_HANDLE);
    queue_ = std::exchange(o.queue_, VK_NULL_HANDLE);
    pool_ = std::exchange(o.pool_, VK_NULL_HANDLE);
    queue_family_ = o.queue_family_;
    queue_graphics_ = o.queue_graphics_;
    properties_ = o.properties_;
    info_ = std::move(o.info_);
    timestamp_bits_ = o.timestamp_bits_;
    validation_ = o.validation_;
  }
  return *this;
}

VulkanContext::~VulkanContext() { destroy(); }

void VulkanContext::destroy() {
  if (device_) {
    vkDeviceWaitIdle(device_);
    if (pool_) vkDestroyCommandPool(device_, pool_, nullptr);
    vkDestroyDevice(device_, nullptr);
  }
  if (messenger_) {
    auto destroy_messenger = reinterpret_cast<PFN_vkDestroyDebugUtilsMessengerEXT>(
        vkGetInstanceProcAddr(instance_, "vkDestroyDebugUtilsMessengerEXT"));
    if (destroy_messenger) destroy_messenger(instance_, messenger_, nullptr);
  }
  if (instance_) vkDestroyInstance(instance_, nullptr);
  instance_ = VK_NULL_HANDLE;
  messenger_ = VK_NULL_HANDLE;
  device_ = VK_NULL_HANDLE;
  pool_ = VK_NULL_HANDLE;
}

Result<std::uint32_t> VulkanContext::find_memory_type(std::uint32_t type_bits, VkMemoryPropertyFlags wanted) const {
  VkPhysicalDeviceMemoryProperties mem{};
  vkGetPhysicalDeviceMemoryProperties(physical_, &mem);
  for (std::uint32_t i = 0; i < mem.memoryTypeCount; ++i) {
    if ((type_bits & (1u << i)) && (mem.memoryTypes[i].propertyFlags & wanted) == wanted) return i;
  }
  return Error{"no Vulkan memory type with properties " + std::to_string(wanted)};
}

bool VulkanContext::supports_optimal_features(VkFormat format, VkFormatFeatureFlags features) const {
  VkFormatProperties p{};
  vkGetPhysicalDeviceFormatProperties(physical_, format, &p);
  return (p.optimalTilingFeatures & features) == features;
}

bool VulkanContext::supports_linear_filter(VkFormat format) const {
  return supports_optimal_features(format, VK_FORMAT_FEATURE_SAMPLED_IMAGE_BIT |
                                               VK_FORMAT_FEATURE_SAMPLED_IMAGE_FILTER_LINEAR_BIT |
                                               VK_FORMAT_FEATURE_TRANSFER_DST_BIT);
}

Status VulkanContext::submit_and_wait(const std::function<void(VkCommandBuffer)>& record) const {
  VkCommandBufferAllocateInfo a{VK_STRUCTURE_TYPE_COMMAND_BUFFER_ALLOCATE_INFO};
  a.commandPool = pool_;
  a.level = VK_COMMAND_BUFFER_LEVEL_PRIMARY;
  a.commandBufferCount = 1;
  VkCommandBuffer cmd = VK_NULL_HANDLE;
  VkResult r = vkAllocateCommandBuffers(device_, &a, &cmd);
  if (r != VK_SUCCESS) return vk_error("vkAllocateCommandBuffers", r);
  VkCommandBufferBeginInfo b{VK_STRUCTURE_TYPE_COMMAND_BUFFER_BEGIN_INFO};
  b.flags = VK_COMMAND_BUFFER_USAGE_ONE_TIME_SUBMIT_BIT;
  vkBeginCommandBuffer(cmd, &b);
  record(cmd);
  vkEndCommandBuffer(cmd);
  VkFenceCreateInfo f{VK_STRUCTURE_TYPE_FENCE_CREATE_INFO};
  VkFence fence = VK_NULL_HANDLE;
  vkCreateFence(device_, &f, nullptr, &fence);
  VkSubmitInfo s{VK_STRUCTURE_TYPE_SUBMIT_INFO};
  s.commandBufferCount = 1;
  s.pCommandBuffers = &cmd;
  r = vkQueueSubmit(queue_, 1, &s, fence);
  if (r == VK_SUCCESS) r = vkWaitForFences(device_, 1, &fence, VK_TRUE, UINT64_MAX);
  vkDestroyFence(device_, fence, nullptr);
  vkFreeCommandBuffers(device_, pool_, 1, &cmd);
  if (r != VK_SUCCESS) return vk_error("one-shot submission", r);
  return ok_status();
}

}  // namespace gazecast::renderer
