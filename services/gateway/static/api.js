// The admin key and authenticated requests to the JSON API. The key lives in this tab's
// sessionStorage only, and travels as a bearer header, never in a URL.

const STORAGE_KEY = "gd-admin-key";

/** An answer other than 2xx; `problem` is the RFC 9457 body when there is one. */
export class ApiError extends Error {
  constructor(status, problem) {
    super(problem.detail || problem.title || `HTTP ${status}`);
    this.status = status;
    this.problem = problem;
  }
}

async function request(path, key, method = "GET") {
  const response = await fetch(path, { method, headers: { Authorization: `Bearer ${key}` }, cache: "no-store" });
  if (!response.ok) {
    let problem = {};
    try {
      problem = await response.json();
    } catch {
      // not a problem document: the status alone says what happened
    }
    throw new ApiError(response.status, problem);
  }
  return response;
}

/** The JSON answer of a GET. A 401 or 403 means the key is no longer good: log out. */
export async function getJson(path) {
  try {
    return await (await request(path, sessionStorage.getItem(STORAGE_KEY))).json();
  } catch (error) {
    if (error instanceof ApiError && (error.status === 401 || error.status === 403)) logout();
    throw error;
  }
}

/** The JSON answer of a POST without a body (an action: cancel, retry, redeliver). */
export async function postJson(path) {
  try {
    return await (await request(path, sessionStorage.getItem(STORAGE_KEY), "POST")).json();
  } catch (error) {
    if (error instanceof ApiError && (error.status === 401 || error.status === 403)) logout();
    throw error;
  }
}

/** A blob: URL of a downloaded artifact (images and models cannot send the header themselves). */
export async function getBlobUrl(path) {
  const response = await request(path, sessionStorage.getItem(STORAGE_KEY));
  return URL.createObjectURL(await response.blob());
}

export function logout() {
  sessionStorage.removeItem(STORAGE_KEY);
  location.reload();
}

/** Run `start` once an admin key is known, asking for one with the login form first. */
export function withLogin(start) {
  const form = document.getElementById("login");
  const app = document.getElementById("app");
  document.getElementById("logout").addEventListener("click", logout);
  const open = () => {
    form.hidden = true;
    app.hidden = false;
    start();
  };
  if (sessionStorage.getItem(STORAGE_KEY)) {
    open();
    return;
  }
  form.hidden = false;
  form.addEventListener("submit", async (event) => {
    event.preventDefault();
    const key = form.elements.key.value.trim();
    const message = document.getElementById("login-error");
    try {
      await request("/v1/admin/overview", key);
    } catch (error) {
      message.textContent = error.status === 403 ? "This key is not an admin key."
        : error.status === 401 ? "This key is not known." : `The gateway answered: ${error.message}`;
      return;
    }
    sessionStorage.setItem(STORAGE_KEY, key);
    open();
  });
}
